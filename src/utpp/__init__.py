"""utpp: unscented-transform pure pursuit path tracking under uncertainty.

The public API is re-exported here; see the README for a short example.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("utpp")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

from utpp.controllers import PurePursuit, Steering, UnscentedPurePursuit
from utpp.frames import to_global, to_vehicle, wrap_angle
from utpp.roads import Circle, Line, Lookahead, Road
from utpp.sim.config import ConfigError, ExperimentConfig, load_config, parse_config
from utpp.sim.simulate import SimulationResult, simulate
from utpp.sim.tracker import Tracker
from utpp.uncertainty.noise import PaperNoise
from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints
from utpp.vehicles.kinematic import Vehicle, exact_arc_update, paper_update

__all__ = [
    "Circle",
    "ConfigError",
    "ExperimentConfig",
    "Line",
    "Lookahead",
    "PaperNoise",
    "PoseCovariance",
    "PurePursuit",
    "Road",
    "SigmaPoints",
    "SimulationResult",
    "Steering",
    "Tracker",
    "UnscentedPurePursuit",
    "Vehicle",
    "__version__",
    "exact_arc_update",
    "load_config",
    "paper_update",
    "parse_config",
    "simulate",
    "to_global",
    "to_vehicle",
    "wrap_angle",
]
