"""Status bits of a controller step, by name, and what a run's status column says.

The low byte is the controller's own (a system's ``status_bits``, e.g. the robot's
SINGULAR); the bits above are the output stage's (LIMITED, in the step's graph) and the
generated C's.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

# Status bits of the step's output stage, computed in its graph (so Python raises them too).
STAGE_BITS = {
    "LIMITED": 0x2000,  # a command was beyond its output limit and is clamped to it
}
# Status bits of every generated step.
C_BITS = {
    "BAD_MEASUREMENT": 0x100,  # a measurement or reference is NaN or infinite
    "BAD_PARAMS": 0x200,  # a parameter is NaN or infinite
    "BAD_RESULT": 0x400,  # the step produced a non-finite value
}
# Status bits of the fixed-point step.
FIXED_BITS = {
    "DIV_BY_ZERO": 0x800,  # a division by zero (or sqrt of a negative): the zero command
    "SATURATED": 0x1000,  # a result saturated; state.saturations counts them
    "INPUT_RANGE": 0x4000,  # a measurement is at the edge of its field's format (clipped)
}


def bit_names(own: Iterable[tuple[str, int]] = ()) -> dict[str, int]:
    """Every status bit by name: the controller's own, then the generated C's."""
    return {**dict(own), **C_BITS, **FIXED_BITS, **STAGE_BITS}


def _codes(status: np.ndarray) -> np.ndarray:
    """A status column as integers (a non-finite entry, as no bit)."""
    codes = np.asarray(status, dtype=float)
    return np.where(np.isfinite(codes), codes, 0).astype(np.int64)


def names_raised(status: np.ndarray, own: Iterable[tuple[str, int]] = ()) -> list[str]:
    """The names of the status bits raised anywhere along a run."""
    seen = int(np.bitwise_or.reduce(_codes(status))) if np.size(status) else 0
    return [name for name, bit in bit_names(own).items() if seen & bit]


def raised(t: np.ndarray, status: np.ndarray, own: Iterable[tuple[str, int]] = ()) -> list[str]:
    """One line per status bit raised along a run: how often and from when.

    e.g. 'SATURATED at 12 of 60001 samples from t = 290.61 s'.
    """
    codes = _codes(status)
    lines = []
    for name, bit in bit_names(own).items():
        hit = np.flatnonzero(codes & bit)
        if hit.size:
            lines.append(f"{name} at {hit.size} of {codes.size} samples "
                         f"from t = {float(t[hit[0]]):.2f} s")  # fmt: skip
    return lines
