# The settle package re-exports its extension module (settle/_settle.pyi has the stubs).
from ._settle import *
from ._settle import __version__ as __version__
