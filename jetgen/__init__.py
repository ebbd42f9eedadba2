"""jetgen: jet-scheduling controllers of flat systems, from CasADi to embedded C.

Pipeline, one module per stage: ``jets`` (jet algebra) -> ``scheduler`` (the
filter (3.13)/(5.69)) -> ``flatsys`` (a flat system and its maps) ->
``controller`` (assembly into one CasADi Function, continuous or discrete) ->
``sim`` (closed loops) -> ``analysis`` / ``plots``.
"""

from .blocks import (
    HeadingError,
    PlanarHeading,
    atan2_inversion,
    pd_track,
    planar_heading,
    principal,
    quotient,
    wrap_angle,
)
from .controller import Controller, Memory, Scheduled, State
from .errors import JetgenError
from .flatsys import FlatSystem, Scenario, controller
from .jets import Jet
from .mechanics import Mechanism
from .params import Option, Param, select
from .scheduler import Chain, JetScheduler, binomial_gains, gains_from_poles

# Everything a system file needs (examples/car.py and examples/arm.py use nothing else).
__all__ = [
    "Chain", "Controller", "FlatSystem", "HeadingError", "Jet", "JetScheduler", "JetgenError",
    "Mechanism", "Memory", "Option", "Param", "PlanarHeading", "Scenario", "Scheduled", "State",
    "atan2_inversion", "binomial_gains", "controller", "gains_from_poles", "pd_track",
    "planar_heading", "principal", "quotient", "select", "wrap_angle",
]  # fmt: skip
__version__ = "0.1.0"
