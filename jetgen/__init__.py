"""jetgen: jet-scheduling controllers of flat systems, from CasADi to embedded C.

Pipeline, one module per stage: ``jets`` (jet algebra) -> ``scheduler`` (the
filter (3.13)/(5.69)) -> ``flatsys`` (a flat system and its maps) ->
``controller`` (assembly into one CasADi Function, continuous or discrete) ->
``sim`` (closed loops) -> ``analysis`` / ``plots``.
"""

from .controller import Controller, Scheduled
from .errors import JetgenError
from .flatsys import FlatSystem, Scenario, controller
from .jets import Jet
from .params import Option, Param
from .scheduler import Chain, JetScheduler, binomial_gains, gains_from_poles

__all__ = [
    "Chain", "Controller", "FlatSystem", "Jet", "JetScheduler", "JetgenError", "Option",
    "Param", "Scenario", "Scheduled", "binomial_gains", "controller", "gains_from_poles",
]  # fmt: skip
__version__ = "0.1.0"
