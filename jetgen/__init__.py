"""jetgen: jet-scheduling controllers of flat systems, from CasADi to embedded C.

Pipeline, one module per stage: ``jets`` (jet algebra) -> ``scheduler`` (the
filter (3.13)/(5.69)) -> ``flatsys`` (a flat system and its maps) ->
``controller`` (assembly into one CasADi Function, continuous or discrete) ->
``sim`` (closed loops) -> ``analysis`` / ``plots``.

The names a system file imports (``from jetgen import Chain, ...``) are loaded as they are
first asked for: ``import jetgen`` alone loads neither CasADi nor numpy, so that the
``jetgen`` program starts where a Ctrl-C is one line (``jetgen.entry``).
"""

from __future__ import annotations

import importlib as _importlib
import sys as _sys
import types as _types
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


def __getattr__(name: str) -> _Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'jetgen' has no attribute {name!r}")
    value = getattr(_importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # asked for once
    return value


def __dir__() -> list[str]:
    return sorted({*(n for n in globals() if not n.startswith("_") or n.startswith("__")),
                   *__all__})  # fmt: skip


class _Package(_types.ModuleType):
    """``jetgen.controller`` is the decorator of ``flatsys``, as system files import it, though
    a submodule has that name too: importing the submodule (which binds it on its package)
    leaves the decorator in place.  The submodule is ``sys.modules["jetgen.controller"]``
    (as it was while ``from .flatsys import controller`` came last in this file)."""

    @property
    def controller(self):
        from .flatsys import controller

        return controller

    @controller.setter
    def controller(self, _submodule) -> None:
        pass


_sys.modules[__name__].__class__ = _Package
