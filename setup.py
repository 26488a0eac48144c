"""Builds the settle Python package with CMake (pyproject.toml has the metadata).

The extension settle._settle is the CMake target settle_python. By default it is built in
build/pip (configured with only the libraries and the module: no tools, tests or benchmarks);
SETTLE_BUILD_DIR=<a configured build tree> builds the target there instead, so a developer's
build (and the suite's pip test) reuses the libraries already compiled. The robot descriptions
go into the package as settle/data/robots, where the installed module finds them.
"""
import os
import pathlib
import re
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = pathlib.Path(__file__).resolve().parent


def version():
    text = (ROOT / "CMakeLists.txt").read_text()
    return re.search(r"project\(settle VERSION (\S+)", text).group(1)


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build = os.environ.get("SETTLE_BUILD_DIR")
        jobs = os.environ.get("SETTLE_BUILD_JOBS", str(os.cpu_count() or 2))
        if build:
            build = pathlib.Path(build).resolve()
        else:
            build = ROOT / "build" / "pip"
            subprocess.run(["cmake", "-S", str(ROOT), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                            f"-DPython3_EXECUTABLE={sys.executable}", "-DSETTLE_BUILD_TESTS=OFF",
                            "-DSETTLE_BUILD_BENCH=OFF", "-DSETTLE_BUILD_EXAMPLES=OFF",
                            "-DSETTLE_BUILD_CLI=OFF", "-DSETTLE_INSTALL=OFF",
                            "-DSETTLE_BUILD_PYTHON=ON"], check=True)
        subprocess.run(["cmake", "--build", str(build), "--target", "settle_python", "-j", jobs],
                       check=True)
        built = sorted((build / "python" / "settle").glob("_settle*.so"))
        if not built:
            raise RuntimeError(f"no settle/_settle*.so under {build}/python after the build")
        target = pathlib.Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(built[-1], target)
        data = target.parent / "data" / "robots"
        data.mkdir(parents=True, exist_ok=True)
        for f in (ROOT / "data" / "robots").iterdir():
            if f.suffix in (".json", ".xml"):
                shutil.copy2(f, data / f.name)


(ROOT / "build" / "setuptools").mkdir(parents=True, exist_ok=True)
setup(
    version=version(),
    packages=["settle"],
    package_dir={"settle": "python/settle"},
    package_data={"settle": ["__init__.pyi", "_settle.pyi", "py.typed"]},
    ext_modules=[Extension("settle._settle", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    options={"build": {"build_base": "build/setuptools"},
             "egg_info": {"egg_base": "build/setuptools"}},
    zip_safe=False,
)
