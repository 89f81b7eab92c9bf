"""simrun: closed-loop quadcopter flights through procedural worlds, measuring how often a depth
estimator lets the drone crash.

- ``Env``: a ``gymnasium.Env`` flying one flight of a suite per episode.
- ``evaluate``: fly a suite with a Python depth estimator (or any built-in or ONNX method) and get
  the same result structure the command line writes.
- ``envelope``: the safe-speed envelope of estimators (callables, method names, ONNX models)
  against the ideal camera, flown and reported as ``simrun envelope`` does.
- ``load_results``: read a result file written by ``simrun`` or ``evaluate``.

The flights are the command line's: the same suite, seed and flight index give the same world,
route and outcome.
"""

from ._simrun import GIT_REVISION, __version__, maps, methods
from .env import Env
from .envelope import envelope
from .evaluate import evaluate
from .results import Results, load_results, table

import gymnasium as _gymnasium

#: ``gymnasium.make("simrun/Flight-v0", map="city")`` makes an ``Env``.
if "simrun/Flight-v0" not in _gymnasium.registry:
    _gymnasium.register(id="simrun/Flight-v0", entry_point="simrun.env:Env")

__all__ = [
    "Env",
    "evaluate",
    "envelope",
    "load_results",
    "Results",
    "table",
    "methods",
    "maps",
    "__version__",
    "GIT_REVISION",
]
