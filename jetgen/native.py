"""A CasADi Function evaluated as compiled C: its generated code, built once per content.

A sampled closed loop of a crane spends its time in the plant: 100 RK4 substeps a sample,
some 87,000 instructions of CasADi's virtual machine (about 0.6 ms a sample on this project's
machines, where the controller's step takes microseconds).  The same instructions compiled by
the host's C compiler run about ten times faster, and in the same order, so the results are
bit-identical (no fast-math; the virtual machine and the C call the same libm).

``compiled(f)`` returns an external Function over a shared library built from CasADi's C of f,
kept under ``$JETGEN_BUILD/native`` (default ``build/native``) by the hash of that C and the
compiler's command: a later run, another test worker or another process loads it instead of
building it again.  A library is written beside its name and renamed into place, so workers
building the same one at once each leave a whole file.  Where no C compiler is found or the
build fails, f itself is returned: the loop is slower, never different.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

# -O1: the loops CasADi writes need no more; -O2 compiles slower and ran no faster.  No
# contraction of a * b + c into one rounding (GCC's default outside ISO C, where the
# processor has a fused multiply-add): the virtual machine rounds both.
CFLAGS = ["-O1", "-fPIC", "-shared", "-ffp-contract=off"]


def _directory() -> Path:
    return Path(os.environ.get("JETGEN_BUILD", "build")) / "native"


def compiled(function: ca.Function) -> ca.Function:
    """``function`` as an external Function of its compiled C, or ``function`` itself where
    the host has no working C compiler."""
    compiler = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if compiler is None:
        return function
    name = function.name()
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    generator.add(function)
    source = generator.dump()
    digest = hashlib.sha256("\0".join([*CFLAGS, source]).encode()).hexdigest()[:16]
    library = _directory() / f"{name}-{digest}.so"
    if not library.is_file():
        try:
            library.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
                work = Path(tmp)
                (work / f"{name}.c").write_text(source)
                built = subprocess.run([compiler, *CFLAGS, f"{name}.c", "-o", library.name,
                                        "-lm"], cwd=work, capture_output=True)  # fmt: skip
                if built.returncode != 0:
                    return function
                (work / library.name).replace(library)
        except OSError:
            return function
    return ca.external(name, str(library.resolve()))
