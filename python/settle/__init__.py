"""settle: input shaping that makes robot arms stop dead.

The extension module settle._settle holds everything; this package re-exports it. Arrays are
numpy float64: 1-D for sequences, (samples, joints) or (samples, axes) for 2-D data, radians,
seconds, hertz (docs/python.md).
"""
from ._settle import *  # noqa: F401,F403
from ._settle import __version__  # noqa: F401
