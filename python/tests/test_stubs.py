"""The type stubs (settle/_settle.pyi, python/make_stubs.py) name exactly what the module has."""
import ast
import inspect
import pathlib

import settle
import settle._settle as ext

STUBS = pathlib.Path(__file__).resolve().parents[1] / "settle" / "_settle.pyi"


def stub_names():
    tree = ast.parse(STUBS.read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
        if isinstance(node, ast.ClassDef):
            names = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
            names |= {n.target.id for n in node.body if isinstance(n, ast.AnnAssign)}
            members[node.name] = {n for n in names if not n.startswith("_")}
    return top, members


def test_stubs_match_the_module():
    top, members = stub_names()
    public = {n for n in dir(ext) if not n.startswith("_")} | {"__version__"}
    assert top == public, f"regenerate with python/make_stubs.py: {sorted(top ^ public)}"
    for name, names in members.items():
        cls = getattr(ext, name)
        have = {n for n, _ in inspect.getmembers(cls) if not n.startswith("_")}
        if issubclass(cls, Exception):
            continue
        assert names <= have and {n for n in vars(cls) if not n.startswith("_")} <= names, name


def test_the_package_reexports_the_module():
    assert settle.identify is ext.identify and settle.__version__ == ext.__version__
