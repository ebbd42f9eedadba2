"""Builds kept by content: a compiled file named by the hash of what made it.

Several test workers, later runs and other processes share such a file instead of building
it again (the controllers' host objects of make check-c, the compiled plants of the
sampled loop).  The caller names the file by its key; ``build_once`` builds it where it is
missing.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from .errors import JetgenError


@functools.cache
def compiler_identity(name: str) -> bytes:
    """Which compiler PATH finds and the first line of its --version: part of the key of a
    build kept by content, so that another compiler builds (and warns) anew."""
    found = subprocess.run([name, "--version"], capture_output=True, text=True)
    first = found.stdout.splitlines()[0] if found.stdout else ""
    return f"{shutil.which(name)}\0{first}".encode()


def content_digest(head: bytes, files: Mapping[str, bytes]) -> str:
    """The hex SHA-256 of ``head`` and of each file's name, length and bytes, in order: the
    key of what is built from ``files``."""
    digest = hashlib.sha256(head)
    for name, content in files.items():
        digest.update(f"\0{name}\0{len(content)}\0".encode() + content)
    return digest.hexdigest()


def build_once(target: Path, files: Mapping[str, bytes], command: Sequence[str]
               ) -> tuple[Path | None, str]:  # fmt: skip
    """``target``, built unless it exists: ``command`` runs in a temporary directory beside
    it that holds ``files``, writes ``target.name`` there, and that file is renamed into
    place (atomic: builders of the same target at once each leave a whole file).  Returns
    (target, the command's output), or (None, its output) where the command fails."""
    if target.is_file():
        return target, ""
    make_directory(target.parent)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        work = Path(tmp)
        for name, content in files.items():
            (work / name).write_bytes(content)
        proc = subprocess.run(list(command), cwd=work, capture_output=True, text=True)
        out = (proc.stdout + proc.stderr).strip()
        if proc.returncode:
            return None, out or f"exit {proc.returncode}"
        (work / target.name).replace(target)
    return target, out


def build_directory(kind: str) -> Path:
    """Where builds of ``kind`` go: ``$JETGEN_BUILD/kind`` (default ``build/kind``), read at
    each call.  A build root that is a file is one line, before anything is built there."""
    root = Path(os.environ.get("JETGEN_BUILD", "build"))
    if root.exists() and not root.is_dir():
        named = "JETGEN_BUILD" if "JETGEN_BUILD" in os.environ else "the default JETGEN_BUILD"
        raise JetgenError(f"the build directory {root} ({named}) is a file, not a directory; "
                          "set JETGEN_BUILD to a directory")  # fmt: skip
    return root / kind


def make_directory(path: Path, refusal: str = "cannot make the build directory {path}"
                   ) -> Path:  # fmt: skip
    """``path`` made with its parents where missing; where it cannot be (a file named build,
    a read-only directory), ``refusal`` (formatted with the path) and why, in one line."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise JetgenError(f"{refusal.format(path=path)}: {exc.strerror or exc}") from None
    return path


@contextlib.contextmanager
def private_build(kind: str, name: str):
    """A directory of this run's own under ``build_directory(kind)``, named after ``name``
    and removed on leaving: builds that run at once (test workers, a user's two shells, two
    systems of one name) never compile or read in one another's files."""
    base = make_directory(build_directory(kind))
    with tempfile.TemporaryDirectory(dir=base, prefix=re.sub(r"[^\w.-]", "_", name) + "-"
                                     ) as work:  # fmt: skip
        yield Path(work)
