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
flags, the compiler (its path, version and target) and the host's machine: a later run,
another test worker or another process loads it instead of building it again.  A library is
written beside its name and renamed into place, so workers building the same one at once each
leave a whole file.  Where no C compiler is found, the build fails or the library does not
load, f itself is returned, with a warning: the loop is slower, never different.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

# -O1: the loops CasADi writes need no more; -O2 compiled slower and ran no faster.
CFLAGS = ["-O1", "-fPIC", "-shared", "-ffp-contract=off"]


def _directory() -> Path:
    return Path(os.environ.get("JETGEN_BUILD", "build")) / "native"


@functools.cache
def _compiler(name: str) -> tuple[str, str] | None:
    """The compiler's path and what identifies its output (version and target), or None."""
    path = shutil.which(name) or shutil.which("gcc")
    if path is None:
        return None
    try:
        version = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
        target = subprocess.run([path, "-dumpmachine"], capture_output=True, text=True,
                                timeout=30)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    first = (version.stdout.splitlines() or [""])[0]
    return path, f"{first}\0{target.stdout.strip()}"


def _fallback(function: ca.Function, why: str) -> ca.Function:
    warnings.warn(f"jetgen: {function.name()} runs in CasADi's virtual machine, about ten "
                  f"times slower than compiled: {why}", RuntimeWarning, stacklevel=3)  # fmt: skip
    return function


def compiled(function: ca.Function) -> ca.Function:
    """``function`` as an external Function of its compiled C, or ``function`` itself where
    the host cannot build or load one."""
    compiler = _compiler(os.environ.get("CC", "cc"))
    if compiler is None:
        return _fallback(function, "no C compiler found (cc, gcc; or $CC)")
    path, identity = compiler
    name = function.name()
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    generator.add(function)
    source = generator.dump()
    key = "\0".join([*CFLAGS, path, identity, platform.machine(), source])
    library = _directory() / f"{name}-{hashlib.sha256(key.encode()).hexdigest()[:16]}.so"
    if not library.is_file():
        try:
            library.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
                work = Path(tmp)
                (work / f"{name}.c").write_text(source)
                built = subprocess.run([path, *CFLAGS, f"{name}.c", "-o", library.name, "-lm"],
                                       cwd=work, capture_output=True, text=True)  # fmt: skip
                if built.returncode != 0:
                    first = (built.stderr.strip().splitlines() or [f"exit {built.returncode}"])
                    return _fallback(function, f"{path} failed: {first[0]}")
                (work / library.name).replace(library)
        except OSError as e:
            return _fallback(function, f"building in {library.parent} failed: {e}")
    try:
        return ca.external(name, str(library.resolve()))
    except RuntimeError as e:  # not a library for this host: built again by the next call
        library.unlink(missing_ok=True)
        return _fallback(function, f"{library} does not load: {str(e).splitlines()[0]}")
