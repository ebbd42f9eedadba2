"""Parameters by their thesis names: numeric ones, symbolic in every graph, and options.

A numeric parameter (a gain k, a mass m, a disturbance delta, an initial value
x3_0) is a CasADi symbol wherever it is used, so the generated C takes it at
run time.  An option (psi=difference, t2=pd) selects between graph structures
and is fixed when the controller is built.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import casadi as ca

from .errors import JetgenError


@dataclass(frozen=True)
class Valid:
    """The values a parameter may take: lo < x (``lo_open``) or lo <= x, and likewise hi.
    Written as in mathematics: ``Valid.parse("> 0")``, ``">= 0"``, ``"< 0"``, ``"[0, 1]"``."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False

    @staticmethod
    def parse(text: str) -> Valid:
        t = text.replace(" ", "")
        for op, make in ((">=", lambda v: Valid(lo=v)), ("<=", lambda v: Valid(hi=v)),
                         (">", lambda v: Valid(lo=v, lo_open=True)),
                         ("<", lambda v: Valid(hi=v, hi_open=True))):  # fmt: skip
            if t.startswith(op):
                return make(float(t[len(op):]))
        if t[:1] in "[(" and t[-1:] in "])" and "," in t:
            lo, hi = (float(v) for v in t[1:-1].split(","))
            return Valid(lo, hi, t[0] == "(", t[-1] == ")")
        raise ValueError(f"not a range: {text!r}")

    def __contains__(self, x: float) -> bool:
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    def __str__(self) -> str:
        if self.hi == math.inf:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        if self.lo == -math.inf:
            return f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return (f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}"
                f"{')' if self.hi_open else ']'}")  # fmt: skip


@dataclass(frozen=True)
class Param:
    """A numeric parameter with its thesis default (None: a scenario or --set must give it)."""

    name: str
    default: float | None
    doc: str = ""
    unit: str = ""
    # The physical range it may take, (lo, hi): the fixed-point C sizes its field from it.
    range: tuple[float, float] | None = None
    # The values it may take at all ("> 0" for a gain or a mass): refused elsewhere by the
    # Python API, the command line and the generated init (BAD_PARAMS).
    valid: str | None = None

    def __post_init__(self):
        if self.valid is not None:
            Valid.parse(self.valid)  # a malformed range is the system author's error

    @property
    def bounds(self) -> Valid | None:
        return None if self.valid is None else Valid.parse(self.valid)


@dataclass(frozen=True)
class Option:
    """A choice between named variants.

    Structural (default): fixed when the controller graph is built.  With
    ``runtime=True`` it is a numeric parameter holding the index of the
    choice, so one generated controller serves every choice; the graph
    selects with ``select``.
    """

    name: str
    default: str
    choices: tuple[str, ...]
    doc: str = ""
    runtime: bool = False

    def as_param(self) -> Param:
        listed = ", ".join(f"{i} {c}" for i, c in enumerate(self.choices))
        return Param(self.name, float(self.choices.index(self.default)), f"{self.doc} ({listed})")

    def index(self, value: object) -> float:
        if isinstance(value, str) and value in self.choices:
            return float(self.choices.index(value))
        if not isinstance(value, str) and float(value) in range(len(self.choices)):  # type: ignore[arg-type]
            return float(value)  # type: ignore[arg-type]
        raise JetgenError(f"option {self.name}: {value!r} is not one of {', '.join(self.choices)}")


def select(index: ca.SX, option: Option, branches: dict[str, ca.SX]) -> ca.SX:
    """The branch of a runtime option chosen by ``index`` (an if-else chain)."""
    result = ca.SX(branches[option.choices[-1]])
    for i in range(len(option.choices) - 2, -1, -1):
        result = ca.if_else(index == i, branches[option.choices[i]], result)
    return result


class Symbols:
    """The symbols of a parameter table: ``p.k`` and ``p["k"]`` are the same SX."""

    def __init__(self, params: Iterable[Param]):
        self._sym: dict[str, ca.SX] = {q.name: ca.SX.sym(q.name) for q in params}

    def __getattr__(self, name: str) -> ca.SX:
        if name.startswith("_"):  # copy's and pickle's probes, and _sym before __init__
            raise AttributeError(name)
        try:
            return self._sym[name]
        except KeyError:
            raise AttributeError(self._unknown(f"p.{name}", name)) from None

    def __getitem__(self, name: str) -> ca.SX:
        try:
            return self._sym[name]
        except (KeyError, TypeError):  # a name that is no key, or cannot be one (a list)
            raise KeyError(self._unknown(f"p[{name!r}]", name)) from None

    def _unknown(self, written: str, name) -> str:
        """What a file's author reads where p.name names no parameter (a misspelt rate)."""
        close = difflib.get_close_matches(name, self._sym, n=1) if isinstance(name, str) else []
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return (f"{written}: no parameter {name!r}{hint} (parameters: "
                f"{', '.join(self._sym) or 'none'})")  # fmt: skip

    def __contains__(self, name: str) -> bool:
        return name in self._sym

    def names(self) -> list[str]:
        return list(self._sym)

    def vector(self, names: Sequence[str]) -> ca.SX:
        return ca.vertcat(*(self._sym[n] for n in names)) if names else ca.SX(0, 1)

    def used_by(self, *exprs: ca.SX) -> list[str]:
        """The parameters (in table order) that any of ``exprs`` depends on."""
        stacked = ca.vertcat(*(ca.vec(ca.SX(e)) for e in exprs))
        return [n for n, s in self._sym.items() if ca.depends_on(stacked, s)]


def parse_assignment(text: str) -> tuple[str, str]:
    """Split ``NAME=VALUE`` as given to ``--set``."""
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not sep or not name or not value:
        raise JetgenError(f"--set expects NAME=VALUE, got {text!r}")
    return name, value


# A decimal number as written in C or Python source: ASCII digits, no digit separators
# (float() would also take '1_0' and full-width digits).
NUMBER = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")


def parse_number(name: str, value: str) -> float:
    text = value.strip()
    if re.fullmatch(r"[+-]?(inf|infinity|nan)", text, re.IGNORECASE):
        raise JetgenError(f"parameter {name}: {value!r} is not a finite number")
    if not NUMBER.fullmatch(text):
        raise JetgenError(f"parameter {name}: {value!r} is not a number")
    number = float(text)
    if not math.isfinite(number):
        raise JetgenError(f"parameter {name}: {value!r} is not a finite number")
    return number


def check_valid(numeric: Sequence[Param], values: Mapping[str, float]) -> None:
    """Refuse a value outside its parameter's valid range, naming the range and the meaning."""
    for q in numeric:
        bounds = q.bounds
        if bounds is not None and q.name in values and values[q.name] not in bounds:
            what = f" ({q.doc})" if q.doc else ""
            raise JetgenError(f"parameter {q.name} = {values[q.name]:g} is outside its valid "
                              f"range {bounds}{what}")  # fmt: skip


def resolve(
    numeric: Sequence[Param],
    options: Sequence[Option],
    *layers: Mapping[str, object],
) -> tuple[dict[str, float], dict[str, str]]:
    """Defaults, then each layer of overrides in turn (scenario, then --set).

    Values may be numbers or strings (from the command line).  An unknown name
    or a malformed value raises JetgenError naming the valid choices.
    """
    values = {q.name: float(q.default) for q in numeric if q.default is not None}
    values.update({o.name: o.as_param().default for o in options if o.runtime})
    required = [q.name for q in numeric if q.default is None]
    chosen = {o.name: o.default for o in options if not o.runtime}
    by_option = {o.name: o for o in options}
    for layer in layers:
        for name, raw in layer.items():
            if name in by_option and by_option[name].runtime:
                values[name] = by_option[name].index(raw)
            elif name in values or name in required:
                values[name] = (
                    parse_number(name, raw) if isinstance(raw, str) else float(raw)  # type: ignore[arg-type]
                )
            elif name in by_option:
                option = by_option[name]
                if raw not in option.choices:
                    raise JetgenError(
                        f"option {name}: {raw!r} is not one of {', '.join(option.choices)}"
                    )
                chosen[name] = str(raw)
            else:
                valid = ", ".join(sorted([*values, *required, *by_option]))
                raise JetgenError(f"unknown parameter {name!r}; valid: {valid}")
    missing = [n for n in required if n not in values]
    if missing:
        raise JetgenError(
            f"parameter {', '.join(missing)} has no default: set it in the scenario or by --set"
        )
    for name, value in values.items():
        if not math.isfinite(value):
            raise JetgenError(f"parameter {name}: {value!r} is not a finite number")
    check_valid(numeric, values)
    return values, chosen
