"""A CasADi Function evaluated as compiled C: its generated code, built once per content.

A sampled closed loop of a crane spends its time in the plant: 100 RK4 substeps a sample,
some 87,000 instructions of CasADi's virtual machine (about 0.6 ms a sample on this project's
machines, where the controller's step takes microseconds).  The same instructions compiled by
the host's C compiler run about ten times faster, and in the same order, so the results are
bit-identical: no fast-math, no contraction of a * b + c.  GCC merges a sin and a cos of one
angle into one sincos call, which glibc computes as its sin and cos (the SIL program's C plant
is compiled the same way; tests/test_native.py checks the identity on the host).  Keeping them
apart (-fno-builtin-sin -fno-builtin-cos) took the crane's cffi loop from 138x to 94x real
time.

``compiled(f)`` returns an external Function over a shared library built from CasADi's C of f,
kept under ``$JETGEN_BUILD/native`` (default ``build/native``) by the hash of that C, the
flags, the compiler (its path and version) and the host's machine: a later run, another test
worker or another process loads it instead of building it again (``jetgen.buildcache``).
Where no C compiler is found, the build (or its directory) fails or the library does not
load, f itself is returned, with a warning: the loop is slower, never different.  A build
root that is a file is an error (``buildcache.build_directory``).
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import warnings
from pathlib import Path

import casadi as ca

from .buildcache import build_directory, build_once, compiler_identity
from .errors import JetgenError

# -O1: the loops CasADi writes need no more; -O2 compiled slower and ran no faster.
CFLAGS = ["-O1", "-fPIC", "-shared", "-ffp-contract=off"]


def _directory() -> Path:
    return build_directory("native")


def _fallback(function: ca.Function, why: str) -> ca.Function:
    warnings.warn(f"jetgen: {function.name()} runs in CasADi's virtual machine, about ten "
                  f"times slower than compiled: {why}", RuntimeWarning, stacklevel=3)  # fmt: skip
    return function


def compiled(function: ca.Function) -> ca.Function:
    """``function`` as an external Function of its compiled C, or ``function`` itself where
    the host cannot build or load one."""
    compiler = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if compiler is None:
        return _fallback(function, "no C compiler found (cc, gcc; or $CC)")
    name = function.name()
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    generator.add(function)
    source = generator.dump()
    directory = _directory()  # a build root that is a file is an error of the set-up: one line
    try:
        key = b"\0".join([compiler_identity(compiler), platform.machine().encode(),
                          *(f.encode() for f in CFLAGS), source.encode()])  # fmt: skip
        library = directory / f"{name}-{hashlib.sha256(key).hexdigest()[:16]}.so"
        built, out = build_once(library, {f"{name}.c": source.encode()},
                                [compiler, *CFLAGS, f"{name}.c", "-o", library.name, "-lm"])
    except (OSError, JetgenError) as e:  # a directory it cannot make (read-only) among them
        return _fallback(function, f"building with {compiler} failed: {e}")
    if built is None:
        return _fallback(function, f"{compiler} failed: {out.splitlines()[0]}")
    try:
        return ca.external(name, str(library.resolve()))
    except RuntimeError as e:  # not a library for this host: built again by the next call
        library.unlink(missing_ok=True)
        return _fallback(function, f"{library} does not load: {str(e).splitlines()[0]}")
