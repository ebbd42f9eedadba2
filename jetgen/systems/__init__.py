"""The systems jetgen knows: every module here that defines ``SYSTEM``.

Adding a flat system is adding one file with a ``FlatSystem`` subclass bound
to ``SYSTEM``; nothing in the pipeline changes.  ``register`` adds a system
defined elsewhere (a test suite, a user's script).
"""

from __future__ import annotations

import importlib
import pkgutil

from ..errors import JetgenError
from ..flatsys import FlatSystem

_classes: dict[str, type[FlatSystem]] = {}
_instances: dict[str, FlatSystem] = {}
_discovered = False


def _discover() -> None:
    global _discovered
    if _discovered:
        return
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        cls = getattr(module, "SYSTEM", None)
        if cls is not None:
            register(cls)
    _discovered = True


def register(cls: type[FlatSystem]) -> type[FlatSystem]:
    if not cls.name:
        raise JetgenError(f"{cls.__name__} has no name")
    _classes[cls.name] = cls
    _instances.pop(cls.name, None)
    return cls


def names() -> list[str]:
    _discover()
    return sorted(_classes)


def get(name: str) -> FlatSystem:
    """The system called ``name`` (built once, its symbols shared)."""
    _discover()
    if name not in _classes:
        raise JetgenError(f"unknown system {name!r}; valid: {', '.join(names())}")
    if name not in _instances:
        _instances[name] = _classes[name]()
    return _instances[name]
