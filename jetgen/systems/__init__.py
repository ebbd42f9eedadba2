"""The systems jetgen knows, and where each comes from.

- every module of this package that binds ``SYSTEM`` (origin ``jetgen``);
- every entry point of the group ``jetgen.systems`` of an installed package, naming a
  FlatSystem subclass or a module that binds ``SYSTEM`` (origin ``entry point NAME (DIST)``);
- a user's Python file, ``path/to/car.py`` or ``path/to/car.py:Car``, whose module binds
  ``SYSTEM`` or defines the named class (origin: the file).

``load`` takes any of these spellings; ``get`` a registered name.  ``register`` adds a
system defined elsewhere (a test suite, a script).  An error in a user's file is a
JetgenError naming the file, the line and the cause.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import pkgutil
import re
import sys
import traceback
from pathlib import Path
from types import ModuleType

from ..errors import JetgenError
from ..flatsys import FlatSystem

ENTRY_POINT_GROUP = "jetgen.systems"
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")

_classes: dict[str, type[FlatSystem]] = {}
_origins: dict[str, str] = {}
_instances: dict[str, FlatSystem] = {}
_discovered = False


def _discover() -> None:
    global _discovered
    if _discovered:
        return
    _discovered = True
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        cls = getattr(module, "SYSTEM", None)
        if cls is not None:
            register(cls, origin="jetgen")
    for ep in sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP),
                     key=lambda e: e.name):  # fmt: skip
        dist = ep.dist.name if ep.dist is not None else "?"
        origin = f"entry point {ep.name} ({dist})"
        try:
            target = ep.load()
        except Exception as exc:  # an installed package's bug: name it, do not crash the CLI
            raise JetgenError(f"{origin}: {_cause(exc)}") from None
        cls = _system_of(target, origin)
        if cls.name not in _classes:  # a shipped system of the same name stays
            register(cls, origin=origin)


def _system_of(target: object, origin: str, class_name: str | None = None) -> type[FlatSystem]:
    """The FlatSystem subclass that ``target`` (a module or a class) names."""
    if isinstance(target, ModuleType):
        if class_name is not None:
            if not hasattr(target, class_name):
                raise JetgenError(f"{origin}: defines no class {class_name!r}")
            target = getattr(target, class_name)
        elif hasattr(target, "SYSTEM"):
            target = target.SYSTEM
        else:
            raise JetgenError(
                f"{origin}: defines no system; bind SYSTEM = <your FlatSystem subclass> "
                "or name the class as FILE.py:ClassName"
            )
    if not (isinstance(target, type) and issubclass(target, FlatSystem)):
        what = f"class {target.__qualname__}" if isinstance(target, type) else \
            f"{type(target).__name__} {target!r}"  # fmt: skip
        raise JetgenError(f"{origin}: {what} is not a FlatSystem subclass")
    if not target.name:
        raise JetgenError(f"{origin}: {target.__name__} has no name (set name = '...')")
    return target


def _where(exc: BaseException, paths: set[Path] | None = None) -> str:
    """'FILE:LINE' of the deepest frame of ``exc`` in one of ``paths`` (else its deepest)."""
    frames = traceback.extract_tb(exc.__traceback__)
    inside = [f for f in frames if paths and Path(f.filename) in paths]
    frame = (inside or frames or [None])[-1]
    return f"{frame.filename}:{frame.lineno}" if frame is not None else ""


def _cause(exc: BaseException, paths: set[Path] | None = None) -> str:
    """'FILE:LINE: Type: message', the line being the deepest one in one of ``paths``."""
    if isinstance(exc, SyntaxError) and exc.filename:
        return f"{exc.filename}:{exc.lineno}: SyntaxError: {exc.msg}"
    message = str(exc).splitlines()[0] if str(exc) else ""
    where = _where(exc, paths)
    return f"{where + ': ' if where else ''}{type(exc).__name__}: {message}".rstrip(": ")


def is_file_spec(spec: str) -> bool:
    """Whether ``spec`` names a Python file (``car.py``, ``dir/car.py:Car``)."""
    path = spec.rsplit(":", 1)[0] if ".py:" in spec else spec
    return path.endswith(".py") or "/" in path or "\\" in path


def load_file(spec: str) -> FlatSystem:
    """Import ``path.py`` (or ``path.py:Class``) and register the system it defines."""
    path_text, class_name = (spec.rsplit(":", 1) if ".py:" in spec else (spec, None))
    path = Path(path_text).expanduser().resolve()
    if path.is_dir():
        raise JetgenError(f"{path_text}: a directory, not a Python file")
    if not path.is_file():
        raise JetgenError(f"{path_text}: no such file")
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
    module_name = f"jetgen_user_{path.stem}_{digest}"
    module_spec = importlib.util.spec_from_file_location(module_name, path)
    if module_spec is None or module_spec.loader is None:
        raise JetgenError(f"{path_text}: not a Python file")
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[module_name] = module  # dataclasses and pickling look the module up
    try:
        module_spec.loader.exec_module(module)
    except JetgenError as exc:  # jetgen refused what the file asked of it: where it asked
        sys.modules.pop(module_name, None)
        inside = any(Path(f.filename) == path for f in traceback.extract_tb(exc.__traceback__))
        raise JetgenError(f"{_where(exc, {path}) if inside else path_text}: {exc}") from None
    except Exception as exc:
        sys.modules.pop(module_name, None)
        raise JetgenError(_cause(exc, {path})) from None
    cls = _system_of(module, str(path_text), class_name)
    _discover()
    known = _origins.get(cls.name)
    if known == "jetgen":  # a file named on the command line may shadow an entry point
        raise JetgenError(
            f"{path_text}: system name {cls.name!r} is taken by jetgen's own; choose another name"
        )
    register(cls, origin=str(path))
    try:
        return get(cls.name)
    except JetgenError as exc:  # what the class declares (orders, limits, domain): its line
        try:
            line = inspect.getsourcelines(cls)[1]
        except (OSError, TypeError):
            raise exc from None
        raise JetgenError(f"{path_text}:{line}: {exc}") from None


def load(spec: str) -> FlatSystem:
    """The system named ``spec``: a registered name, or a file ``path.py[:Class]``."""
    if is_file_spec(spec):
        return load_file(spec)
    return get(spec)


def register(cls: type[FlatSystem], origin: str = "registered") -> type[FlatSystem]:
    if not cls.name:
        raise JetgenError(f"{cls.__name__} has no name")
    # The names become directories (generated/SYSTEM/CONTROLLER) and C prefixes.
    for kind, name in [("system name", cls.name),
                       *(("controller name", c) for c in cls.controller_names())]:  # fmt: skip
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise JetgenError(f"{origin}: {kind} {name!r} is not a plain name: a letter, then "
                              "letters, digits, '_' or '-'")  # fmt: skip
    _classes[cls.name] = cls
    _origins[cls.name] = origin
    _instances.pop(cls.name, None)
    return cls


def names() -> list[str]:
    """The shipped and installed systems (a file's system is loaded when named, not listed)."""
    _discover()
    return sorted(n for n in _classes if not _origins[n].endswith(".py"))


def origin(name: str) -> str:
    """Where system ``name`` comes from: 'jetgen', 'entry point ...', or its file."""
    _discover()
    return _origins[name]


def command_name(name: str) -> str:
    """How a command line names system ``name``: its file where it came from one."""
    where = _origins.get(name, "jetgen")
    if not where.endswith(".py"):
        return name
    path = Path(where)
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _user_paths() -> set[Path]:
    return {Path(o) for o in _origins.values() if o.endswith(".py")}


def in_user_file(exc: BaseException) -> str | None:
    """'FILE:LINE: Type: message' where ``exc`` was raised in a user's system file (its
    controller, its maps), else None: the error is then jetgen's own."""
    paths = _user_paths()
    if not any(Path(f.filename) in paths for f in traceback.extract_tb(exc.__traceback__)):
        return None
    return _cause(exc, paths)


def get(name: str) -> FlatSystem:
    """The system called ``name`` (built once, its symbols shared)."""
    _discover()
    if name not in _classes:
        raise JetgenError(
            f"unknown system {name!r}; valid: {', '.join(names())} "
            "(or a file: path/to/system.py[:ClassName])"
        )
    if name not in _instances:
        try:
            _instances[name] = _classes[name]()
        except JetgenError:
            raise
        except Exception as exc:
            raise JetgenError(f"{name}: building the system failed: "
                              f"{_cause(exc, _user_paths())}") from None
    return _instances[name]
