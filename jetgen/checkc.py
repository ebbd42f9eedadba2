"""make check-c: the generated C under strict compilers, an analyzer, MISRA and a stack bound.

For every controller in ``generated/``:

- gcc and clang with ``-std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wcast-qual
  -Werror`` (and ``-Wdouble-promotion`` for float), for the host, and arm-none-eabi-gcc with
  the same warnings and the firmware's flags for the Cortex-M0 (clang's warnings all come from
  its front end: it only parses, ``-fsyntax-only``);
- ``gcc -fanalyzer`` (its findings are errors) at -O0, where gcc 12 explores the long fixed-point
  steps in half the time of -O1 and gives up on fewer paths (``-Wanalyzer-too-complex``);
- the stack of ``PREFIX_step`` and ``PREFIX_init`` in the Cortex-M0 build (``-fstack-usage``):
  static, and at most STACK_BOUND bytes;
- what the Cortex-M0 object calls (``arm-none-eabi-nm -u``): a float build no soft-double
  helper and no double libm function, a fixed build nothing at all (no soft-float, no 64-bit
  multiply, shift or division helper of 40-450 instructions, no libm);
- cppcheck's MISRA C:2012 addon: the findings per rule, summed over all controllers, must be
  exactly those of the deviation record ``docs/MISRA.md`` (a rule by rule reason for each):
  a new finding fails, and so does a record that claims more than is found (it is stale).

``python -m jetgen.checkc [--jobs N] [--write-record]``; exit 1 on any finding, with one line
per finding.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from .buildcache import build_directory, build_once, compiler_identity, content_digest
from .count import ARM_FLAGS

# The nRF51 of the PIL target has 16 KB of RAM; a controller step may take a quarter of it.
STACK_BOUND = 4096
WARNINGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wshadow",
            "-Wcast-qual", "-Werror"]  # fmt: skip
# clang's path-insensitive test that every variable is set on every path to a read: the fixed
# steps set a guarded block's variables in its else (GCC's -Wmaybe-uninitialized and
# -fanalyzer both miss a missing one there).
CLANG_WARNINGS = ["-Wconditional-uninitialized"]
RECORD = Path("docs") / "MISRA.md"
_ROW = re.compile(r"^\|\s*(\d+\.\d+)\s*\|\s*(\d+)\s*\|(.*)\|\s*$")


@dataclass
class Result:
    directory: Path
    errors: list[str] = field(default_factory=list)
    misra: Counter = field(default_factory=Counter)
    stack: dict[str, int] = field(default_factory=dict)
    calls: list[str] = field(default_factory=list)  # the Cortex-M0 object's undefined symbols


def targets(root: Path) -> list[Path]:
    """Every generated controller directory (SYSTEM/CONTROLLER/VARIANT) under root/generated."""
    return sorted(p.parent for p in (root / "generated").glob("*/*/*/*.c"))


def _run(cmd: list[str], cwd: Path) -> tuple[int, str]:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    return proc.returncode, (proc.stdout + proc.stderr).strip()


LIBM = frozenset({"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh",
                  "tanh", "hypot", "sqrt", "cbrt", "floor", "ceil", "round", "trunc", "fabs",
                  "fmod", "fmin", "fmax", "remainder", "pow", "exp", "expm1", "log", "log1p",
                  "log2", "log10", "erf"})  # double libm (a float build calls the ...f ones)


def _double_helper(symbol: str) -> bool:
    """An EABI soft-double helper: double arithmetic (__aeabi_d*, __aeabi_cd*) or a
    conversion to double (__aeabi_f2d, __aeabi_i2d, __aeabi_l2d, ...)."""
    return symbol.startswith(("__aeabi_d", "__aeabi_cd")) or (
        symbol.startswith("__aeabi_") and symbol.endswith("2d"))


def call_errors(variant: str, undefined: list[str]) -> list[str]:
    """What a variant's Cortex-M0 object may not call, among its undefined symbols."""
    if variant == "float":
        doubles = [s for s in undefined if _double_helper(s)]
        double_libm = sorted(LIBM & set(undefined))
        return ([f"the float build calls soft-double helpers {doubles}"] if doubles else []) + (
            [f"the float build calls double libm {double_libm}"] if double_libm else [])
    if variant == "fixed" and undefined:
        return [f"the fixed build calls {undefined} (it may call nothing: no soft float, no "
                "64-bit helper, no libm)"]  # fmt: skip
    return []


def _extra(directory: Path) -> list[str]:
    """The warnings a variant adds to WARNINGS."""
    return ["-Wdouble-promotion"] if directory.name == "float" else []


class HostBuild(NamedTuple):
    """How a controller's host object is built: its path (named by the hash of the rest),
    the bytes of its directory's files, and the gcc command."""

    target: Path
    files: dict[str, bytes]
    command: list[str]


def host_build(directory: Path, source: Path | None = None) -> HostBuild:
    """The build of ``host_object``, without running it (OSError where gcc is missing).

    The files are read once: hashed, then compiled from a copy of those bytes, so that a
    directory regenerated meanwhile cannot put another content's object under their key."""
    source = source or next(directory.glob("*.c"))
    command = ["gcc", *WARNINGS, *_extra(directory), "-O2", "-fPIC", "-c"]
    files = {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}
    digest = content_digest(compiler_identity("gcc") + b"\0" + "\0".join(command).encode(),
                            files)  # fmt: skip
    objects = build_directory("objects").resolve()
    obj = objects / f"{source.stem}-{digest[:16]}.o"
    return HostBuild(obj, files, [*command, source.name, "-o", obj.name])


def host_object(directory: Path) -> tuple[Path | None, str]:
    """The controller's host object (gcc -O2 -fPIC with the strict warnings), compiled once
    per content of its directory and compiler: check_one's compilation, the object whose
    symbols tests/test_c_contract.py reads, and the one the cffi module links (sil.load).
    (None, gcc's output) where it does not compile."""
    return build_once(*host_build(directory))


def check_one(directory: Path, misra: bool = True) -> Result:
    result = Result(directory)
    source = next(directory.glob("*.c"))
    prefix = source.stem
    extra = _extra(directory)
    host, out = host_object(directory)
    if host is None:
        result.errors.append(f"{source}: gcc: {out.splitlines()[0]}")
    rc, out = _run(["clang", *WARNINGS, *CLANG_WARNINGS, *extra, "-fsyntax-only", source.name],
                   directory)  # fmt: skip
    if rc:
        result.errors.append(f"{source}: clang: {out.splitlines()[0] if out else rc}")
    rc, out = _run(["gcc", "-std=c99", "-O0", "-fanalyzer", "-Werror", "-c", source.name,
                    "-o", os.devnull], directory)  # fmt: skip
    if rc:
        result.errors.append(f"{source}: gcc -fanalyzer: {out.splitlines()[0] if out else rc}")
    with tempfile.TemporaryDirectory() as tmp:
        obj = Path(tmp) / f"{prefix}.o"
        rc, out = _run(["arm-none-eabi-gcc", *WARNINGS, *extra, *ARM_FLAGS, "-fstack-usage",
                        "-c", str(source.resolve()), "-o", str(obj)], directory)  # fmt: skip
        if rc:
            result.errors.append(f"{source}: arm-none-eabi-gcc: {out.splitlines()[0]}")
        else:
            for line in obj.with_suffix(".su").read_text().splitlines():
                # file:line:col:function<TAB>bytes<TAB>static|dynamic|bounded
                where, size, kind = line.rsplit("\t", 2)
                name = where.rsplit(":", 1)[-1]
                if name not in (f"{prefix}_step", f"{prefix}_init"):
                    continue
                result.stack[name] = int(size)
                if kind != "static" or int(size) > STACK_BOUND:
                    result.errors.append(f"{source}: {name} takes {size} bytes of stack ({kind}); "
                                         f"the bound is {STACK_BOUND}")  # fmt: skip
            _, out = _run(["arm-none-eabi-nm", "-u", str(obj)], directory)
            result.calls = [line.split()[-1] for line in out.splitlines() if line.strip()]
            result.errors += [f"{source}: {e}" for e in call_errors(directory.name, result.calls)]
    if misra:
        result.misra = misra_findings(directory, source)
    return result


def _misra_addon() -> Path:
    """cppcheck's MISRA addon script, where the distribution put it."""
    exe = shutil.which("cppcheck")
    roots = [Path(exe).resolve().parent.parent] if exe else []
    for root in [*roots, Path("/usr")]:
        for pattern in ("share/cppcheck/addons/misra.py", "lib/*/cppcheck/addons/misra.py",
                        "lib/cppcheck/addons/misra.py"):  # fmt: skip
            found = sorted(root.glob(pattern))
            if found:
                return found[0]
    raise FileNotFoundError("cppcheck's addons/misra.py (make setup installs cppcheck)")


def misra_findings(directory: Path, source: Path) -> Counter:
    """cppcheck's MISRA C:2012 findings in one generated C file and the headers it includes,
    by rule ('10.1': 129); cppcheck's own findings count as 'cppcheck: ID'.

    cppcheck writes its dump, then the addon reads it: the same findings as
    ``cppcheck --addon=misra``, in seconds where that takes minutes on the cranes' long steps."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for f in directory.iterdir():
            shutil.copy(f, work / f.name)
        _, own = _run(["cppcheck", "--dump", "--std=c99", "--quiet", "--max-configs=1",
                       "--suppress=missingIncludeSystem", "--suppress=toomanyconfigs",
                       "--template={id}", source.name],
                      work)  # fmt: skip
        _, out = _run([sys.executable, str(_misra_addon()), "-q", "--no-summary",
                       f"{source.name}.dump"], work)  # fmt: skip
    found = Counter()
    for line in own.splitlines():
        if line.strip():
            found[f"cppcheck: {line.strip()}"] += 1
    for m in re.finditer(r"\[misra-c2012-(\d+\.\d+)\]", out):
        found[m.group(1)] += 1
    return found


def read_record(path: Path) -> dict[str, tuple[int, str]]:
    """The deviation record's rows: rule -> (findings, reason)."""
    rows = {}
    if path.exists():
        for line in path.read_text().splitlines():
            m = _ROW.match(line)
            if m:
                rows[m.group(1)] = (int(m.group(2)), m.group(3).strip())
    return rows


def compare_record(found: Counter, record: dict[str, tuple[int, str]]) -> list[str]:
    errors = []
    for rule in sorted(set(found) | set(record), key=_rule_key):
        n = found.get(rule, 0)
        if rule not in record:
            errors.append(f"MISRA {rule}: {n} new finding(s), not in the deviation record {RECORD}")
            continue
        allowed, reason = record[rule]
        if n != allowed:
            errors.append(f"MISRA {rule}: {n} finding(s), the deviation record {RECORD} says "
                          f"{allowed}; {'remove the new ones' if n > allowed else 'update it'}")
        if not reason or reason.startswith("TODO"):
            errors.append(f"MISRA {rule}: the deviation record {RECORD} gives no reason")
    return errors


_TARGET_ROW = re.compile(r"^\|\s*([\w.-]+/[\w.-]+/\w+)\s*\|\s*(\d+)\s*\|(.*)\|\s*$")


def _by_rule(counts: Counter) -> str:
    ordered = sorted(counts.items(), key=lambda kv: _rule_key(kv[0]))
    return ", ".join(f"{r}: {n}" for r, n in ordered)


def compare_targets(per_target: dict[str, Counter], path: Path) -> list[str]:
    """Each controller's findings by rule against the record's row for it."""
    rows = {}
    if path.exists():
        for line in path.read_text().splitlines():
            m = _TARGET_ROW.match(line)
            if m:
                rows[m.group(1)] = m.group(3).strip()
    errors = []
    for name, counts in sorted(per_target.items()):
        if rows.get(name) != _by_rule(counts):
            errors.append(f"MISRA in {name}: {_by_rule(counts) or 'none'}; the deviation record "
                          f"says {rows.get(name, 'nothing')}")  # fmt: skip
    return errors


def write_record(path: Path, found: Counter, per_target: dict[str, Counter]) -> None:
    """Rewrite the record's counts from this run, keeping every rule's reason."""
    old = read_record(path)
    text = path.read_text() if path.exists() else HEADER
    head = text.split(TABLE_HEAD)[0] if TABLE_HEAD in text else HEADER
    lines = [head.rstrip() + "\n", "", TABLE_HEAD, "|---|---|---|"]
    for rule in sorted(found, key=_rule_key):
        lines.append(f"| {rule} | {found[rule]} | {old.get(rule, (0, 'TODO'))[1]} |")
    lines += ["", PER_TARGET, "", "| controller | findings | by rule |", "|---|---|---|"]
    for name, counts in sorted(per_target.items()):
        lines.append(f"| {name} | {sum(counts.values())} | {_by_rule(counts)} |")
    path.write_text("\n".join(lines) + "\n")


TABLE_HEAD = "| rule | findings | reason |"
PER_TARGET = "## Findings per controller"
HEADER = "# MISRA C:2012 deviation record of the generated C\n"


def _rule_key(rule: str):
    try:
        return (0, *(int(x) for x in rule.split(".")))
    except ValueError:
        return (1, rule)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m jetgen.checkc", description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=".", help="the project (holding generated/ and docs/)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--write-record", action="store_true",
                    help=f"rewrite the counts in {RECORD} from this run (keeping the reasons)")
    args = ap.parse_args(argv)
    root = Path(args.root)
    dirs = targets(root)
    if not dirs:
        print(f"check-c: no generated C under {root / 'generated'}", file=sys.stderr)
        return 2
    results: list[Result] = []
    with concurrent.futures.ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for i, res in enumerate(pool.map(check_one, dirs), 1):
            results.append(res)
            print(f"\rcheck-c: {i}/{len(dirs)} {res.directory.relative_to(root)}"
                  f"{' ' * 20}", end="", file=sys.stderr, flush=True)  # fmt: skip
    print(file=sys.stderr)
    errors = [e for r in results for e in r.errors]
    found = sum((r.misra for r in results), Counter())
    per_target = {str(r.directory.relative_to(root / "generated")): r.misra for r in results}
    if args.write_record:
        write_record(root / RECORD, found, per_target)
    errors += compare_record(found, read_record(root / RECORD))
    errors += compare_targets(per_target, root / RECORD)
    worst = max(((n, r.directory, f) for r in results for f, n in r.stack.items()), default=None)
    for line in errors:
        print(f"check-c: {line}")
    summary = (f"check-c: {len(dirs)} controllers, gcc + clang strict, gcc -fanalyzer, "
               f"{sum(found.values())} MISRA findings in {len(found)} rules as recorded")
    if worst:
        summary += f", largest stack {worst[0]} bytes ({worst[2]}) of {STACK_BOUND}"
    print(summary if not errors else f"check-c: {len(errors)} problem(s)")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
