"""jetgen: jet-scheduling controllers of flat systems, from CasADi to embedded C.

Pipeline, one module per stage: ``jets`` (jet algebra) -> ``scheduler`` (the
filter (3.13)/(5.69)) -> ``flatsys`` (a flat system and its maps) ->
``controller`` (assembly into one CasADi Function, continuous or discrete) ->
``sim`` (closed loops) -> ``analysis`` / ``plots``.

The names a system file imports (``from jetgen import Chain, ...``) are loaded as they are
first asked for: ``import jetgen`` alone loads neither CasADi nor numpy, so that the
``jetgen`` program starts where a Ctrl-C is one line (``jetgen.entry``).
"""

import importlib as _importlib
import importlib.util as _util
import sys as _sys
import types as _types
from typing import TYPE_CHECKING as _TYPE_CHECKING
from typing import Any as _Any

# Everything a system file needs (examples/car.py and examples/arm.py use nothing else), by
# the module that defines it.
_EXPORTS = {
    "blocks": ("HeadingError", "PlanarHeading", "atan2_inversion", "pd_track",
               "planar_heading", "principal", "quotient", "wrap_angle"),
    "controller": ("Controller", "Memory", "Scheduled", "State"),
    "errors": ("JetgenError",),
    "flatsys": ("FlatSystem", "Scenario", "controller"),  # (the decorator: see _Package)
    "jets": ("Jet",),
    "mechanics": ("Mechanism",),
    "params": ("Option", "Param", "select"),
    "scheduler": ("Chain", "JetScheduler", "binomial_gains", "gains_from_poles"),
}  # fmt: skip
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_MODULE_OF)
__version__ = "0.1.0"


if _TYPE_CHECKING:  # the names as checkers and editors should see them
    from .blocks import HeadingError as HeadingError
    from .blocks import PlanarHeading as PlanarHeading
    from .blocks import atan2_inversion as atan2_inversion
    from .blocks import pd_track as pd_track
    from .blocks import planar_heading as planar_heading
    from .blocks import principal as principal
    from .blocks import quotient as quotient
    from .blocks import wrap_angle as wrap_angle
    from .controller import Controller as Controller
    from .controller import Memory as Memory
    from .controller import Scheduled as Scheduled
    from .controller import State as State
    from .errors import JetgenError as JetgenError
    from .flatsys import FlatSystem as FlatSystem
    from .flatsys import Scenario as Scenario
    from .flatsys import controller as controller
    from .jets import Jet as Jet
    from .mechanics import Mechanism as Mechanism
    from .params import Option as Option
    from .params import Param as Param
    from .params import select as select
    from .scheduler import Chain as Chain
    from .scheduler import JetScheduler as JetScheduler
    from .scheduler import binomial_gains as binomial_gains
    from .scheduler import gains_from_poles as gains_from_poles


def __getattr__(name: str) -> _Any:
    """An exported name, loaded from its module; or a submodule, as ``import jetgen`` made
    every one it imported an attribute while it imported them all."""
    module = _MODULE_OF.get(name)
    if module is not None:
        value = getattr(_importlib.import_module(f".{module}", __name__), name)
        globals()[name] = value  # asked for once
        return value
    if not name.startswith("_") and _util.find_spec(f"{__name__}.{name}") is not None:
        return _importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'jetgen' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*(n for n in globals() if not n.startswith("_") or n.startswith("__")),
                   *__all__})  # fmt: skip


_NO_OVERRIDE = object()


class _Package(_types.ModuleType):
    """``jetgen.controller`` is the decorator of ``flatsys``, as system files import it, though
    a submodule has that name too: importing the submodule (which binds it on its package)
    leaves the decorator in place.  The submodule is ``sys.modules["jetgen.controller"]``
    (as it was while ``from .flatsys import controller`` came last in this file).  Anything
    else assigned to it (a test's patch) stands until it is deleted."""

    @property
    def controller(self):
        override = self.__dict__.get("_controller_override", _NO_OVERRIDE)
        if override is not _NO_OVERRIDE:
            return override
        from .flatsys import controller

        return controller

    @controller.setter
    def controller(self, value) -> None:
        if value is not _sys.modules.get(f"{self.__name__}.controller"):
            self.__dict__["_controller_override"] = value

    @controller.deleter
    def controller(self) -> None:
        self.__dict__.pop("_controller_override", None)


_sys.modules[__name__].__class__ = _Package
