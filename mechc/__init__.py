"""mechc: a declarative language and compiler toolchain for planar mechanisms.

The package maps the repository's folders: ``mechc.grammar`` (grammar/), ``mechc.compiler``
(compiler/), ``mechc.runtime`` (runtime/), ``mechc.stdlib`` (stdlib/); ``mechc.cli`` is the
command line.

>>> import mechc
>>> result = mechc.compile_text('''
... mechanism crank {
...     ground O = (0, 0)
...     joint  A = polar(3 cm, 30 deg)
...     link arm = [O, A]
...     drive d rotary at O from ground to A { speed 60 rpm }
... }''')
>>> [round(c, 6) for c in (result.models[0].points[1].x, result.models[0].points[1].y)]
[25.980762, 15.0]
"""

from importlib.metadata import PackageNotFoundError, version

from .api import Mechanism, MechcError, SimulationError, load, loads
from .compiler import CompileResult, Model, compile_file, compile_text

try:
    __version__ = version("mechc")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["CompileResult", "Mechanism", "MechcError", "Model", "SimulationError",
           "__version__", "compile_file", "compile_text", "load", "loads"]
