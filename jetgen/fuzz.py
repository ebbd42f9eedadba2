"""libFuzzer over every generated controller: measurements, parameters and state bytes.

Each controller's target (``templates/fuzz_main.c.j2``) is the committed C built by clang
with AddressSanitizer and UndefinedBehaviorSanitizer, recovery off; libFuzzer mutates inputs
from the seeds in ``fuzz/corpus/SYSTEM/CONTROLLER/VARIANT`` (closed-loop samples of the
controller's first scenario, written by ``python -m jetgen.fuzz --seed``).  A run fails on a
sanitizer report, a crash, or a broken contract (module doc of the template).

    python -m jetgen.fuzz                   # make fuzz: 10^6 executions per controller
    python -m jetgen.fuzz --runs 2000       # make test's short pass (tests/test_fuzz.py)
    python -m jetgen.fuzz --seed            # rewrite the seed corpus from the controllers
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import systems
from .buildcache import build_directory, compiler_identity, make_directory
from .codegen import _environment, all_targets, default_out, prefix_of
from .codegen.fixemit import to_field
from .controller import identifier
from .errors import JetgenError
from .flatsys import controller_scenarios
from .sim import prepare, record_inputs

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "fuzz" / "corpus"
SANITIZE = ["-fsanitize=fuzzer,address,undefined,signed-integer-overflow,shift",
            "-fno-sanitize-recover=all"]  # fmt: skip
# Line tables are what a sanitizer's stack trace prints (file:line); full debug information
# would double the build of a crane's step and add nothing to a report.
CLANG_FLAGS = ["-std=c99", "-O1", "-gline-tables-only", *SANITIZE]
SEEDS = 8  # closed-loop samples per controller in the seed corpus
DONE = re.compile(r"Done (\d+) runs")


@dataclass
class Result:
    target: str
    runs: int
    ok: bool
    seconds: float
    report: str  # the sanitizer's or libFuzzer's own words when not ok


def _scenario(system, controller: str) -> str:
    scenarios = controller_scenarios(system, controller)
    if not scenarios:
        raise JetgenError(f"{system.name}/{controller}: no scenario to seed the fuzzer from")
    return scenarios[0].name


def _state_fields(system, controller: str, variant: str, root: Path) -> list[str]:
    """The state struct's fields, read from the generated C (no controller build)."""
    prefix = prefix_of(system, controller, variant)
    cdef = (default_out(system.name, controller, variant, root) / f"{prefix}.cdef").read_text()
    body = re.search(r"typedef struct \{([^}]*)\} " + prefix + "_state_t;", cdef)
    if body is None:
        raise JetgenError(f"fuzz: no state struct in {prefix}.cdef")
    return re.findall(r"\b(\w+);", body.group(1))


def _own(fields: list[str]) -> list[str]:
    return [n for n in fields if n not in ("saturations", "guard", "unused_")
            and not n.startswith("derived_")]  # fmt: skip


def harness(system_name: str, controller: str, variant: str, root: Path = ROOT) -> str:
    system = systems.get(system_name)
    fields = _state_fields(system, controller, variant, root)
    return _environment().get_template("fuzz_main.c.j2").render(
        prefix=prefix_of(system, controller, variant),
        scenario=identifier(_scenario(system, controller)),
        inputs=list(system.inputs), states=_own(fields),
        derived=[n for n in fields if n.startswith("derived_")], fixed=variant == "fixed",
    )  # fmt: skip


def build(system_name: str, controller: str, variant: str, root: Path = ROOT) -> Path:
    """The target's binary, built once per content (compiler, flags, harness and the C under
    ``root``)."""
    system = systems.get(system_name)
    prefix = prefix_of(system, controller, variant)
    gen = default_out(system_name, controller, variant, root)
    source = harness(system_name, controller, variant, root)
    digest = hashlib.sha256(compiler_identity("clang") + b"\0" + " ".join(CLANG_FLAGS).encode()
                            + b"\0" + source.encode())  # fmt: skip
    for path in sorted(gen.iterdir()):
        digest.update(path.read_bytes())
    builds = build_directory("fuzz")  # $JETGEN_BUILD/fuzz, as every other build
    out = builds / f"{prefix}-{digest.hexdigest()[:12]}"
    binary = out / "fuzz"
    if binary.is_file():
        return binary
    if shutil.which("clang") is None:
        raise JetgenError("fuzz: clang is missing (make setup installs it)")
    make_directory(builds)
    work = Path(tempfile.mkdtemp(prefix=f".{prefix}.", dir=builds))
    (work / "fuzz_main.c").write_text(source)
    done = subprocess.run(["clang", *CLANG_FLAGS, f"-I{gen}", str(work / "fuzz_main.c"),
                           str(gen / f"{prefix}.c"), "-lm", "-o", str(work / "fuzz")],
                          capture_output=True, text=True)  # fmt: skip
    if done.returncode != 0:
        shutil.rmtree(work, ignore_errors=True)
        raise JetgenError(f"fuzz: {prefix} does not build: {done.stderr.strip()[:500]}")
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        work.rename(out)
    except OSError:  # built concurrently by another process: use theirs
        shutil.rmtree(work, ignore_errors=True)
    return binary


def _encode(values: np.ndarray, variant: str, fracs: list[int]) -> bytes:
    if variant == "double":
        return np.asarray(values, "<f8").tobytes()
    if variant == "float":
        return np.asarray(values, "<f4").tobytes()
    return np.array([to_field(float(v), f) for v, f in zip(values, fracs, strict=True)],
                    "<i4").tobytes()  # fmt: skip


def seed(system_name: str, controller: str, variant: str) -> Path:
    """Write the seed corpus: SEEDS closed-loop samples as measurement structs, mode 0."""
    system = systems.get(system_name)
    run = prepare(system, controller, _scenario(system, controller))
    X, R, _ = record_inputs(run, samples=10**9)
    picks = np.linspace(0, X.shape[0] - 1, SEEDS).round().astype(int)
    fracs: list[int] = []
    if variant == "fixed":
        header = default_out(system_name, controller, variant, ROOT) / \
            f"{prefix_of(system, controller, variant)}.h"
        q = dict(re.findall(r"#define \w+_Q_(\w+) (-?\d+)", header.read_text()))
        fracs = [int(q[n]) for n in [*system.states, *run.controller.reference_names]]
    directory = CORPUS / system_name / controller / variant
    shutil.rmtree(directory, ignore_errors=True)
    directory.mkdir(parents=True)
    for k, i in enumerate(picks):
        data = bytes([0]) + _encode(np.concatenate([X[i], R[i]]), variant, fracs)
        (directory / f"sample-{k}").write_bytes(data)
    return directory


def fuzz(system_name: str, controller: str, variant: str, runs: int, seed_value: int = 1,
         root: Path = ROOT) -> Result:  # fmt: skip
    target = f"{system_name}/{controller}/{variant}"
    binary = build(system_name, controller, variant, root)
    corpus = CORPUS / system_name / controller / variant
    if not corpus.is_dir():
        raise JetgenError(f"fuzz: no seed corpus for {target}: python -m jetgen.fuzz --seed")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as new:  # units found now; the committed seeds stay
        done = subprocess.run([str(binary), f"-runs={runs}", f"-seed={seed_value}",
                               "-print_final_stats=1", f"-artifact_prefix={new}/", new,
                               str(corpus)], capture_output=True, text=True)  # fmt: skip
    seconds = time.perf_counter() - start
    count = DONE.search(done.stderr)
    ok = done.returncode == 0 and count is not None
    report = "" if ok else "\n".join(line for line in done.stderr.splitlines()
                                     if "ERROR" in line or "runtime error" in line
                                     or "SUMMARY" in line)[:2000]  # fmt: skip
    return Result(target, int(count.group(1)) if count else 0, ok, seconds, report)


def targets(selection: list[str] | None = None) -> list[tuple[str, str, str]]:
    chosen = all_targets()
    if selection:
        chosen = [t for t in chosen if "/".join(t) in selection or t[0] in selection]
    return chosen


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m jetgen.fuzz", description=__doc__)
    parser.add_argument("targets", nargs="*", help="SYSTEM or SYSTEM/CONTROLLER/VARIANT")
    parser.add_argument("--runs", type=int, default=10**6)
    parser.add_argument("--seed", action="store_true", help="rewrite the seed corpus")
    parser.add_argument("--report", type=Path, default=Path("out/fuzz/report.md"))
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="fuzzers run side by side (default: the cores)")
    args = parser.parse_args(argv)
    try:
        chosen = targets(args.targets)
        if args.seed:
            for t in chosen:
                print(f"seeded {seed(*t)}")
            return 0
        rows, failed = [], 0
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:  # clang, then the fuzzers
            list(pool.map(lambda t: build(*t), chosen))
            results = pool.map(lambda t: fuzz(*t, runs=args.runs), chosen)
            for k, r in enumerate(results, 1):
                failed += not r.ok
                print(f"[{k}/{len(chosen)}] {r.target}: {r.runs} executions in "
                      f"{r.seconds:.1f} s, {'no finding' if r.ok else 'FINDING'}",
                      flush=True)  # fmt: skip
                if not r.ok:
                    print(r.report)
                rows.append(f"| {r.target} | {r.runs} | {'0' if r.ok else '1'} | "
                            f"{r.seconds:.1f} |")  # fmt: skip
    except JetgenError as exc:
        print(f"fuzz: {exc}", file=sys.stderr)
        return 2
    args.report.parent.mkdir(parents=True, exist_ok=True)
    args.report.write_text("# make fuzz\n\nlibFuzzer with ASan and UBSan (recovery off) over "
                           "measurements, parameters and state bytes.\n\n"
                           "| controller | executions | findings | seconds |\n|---|---|---|---|\n"
                           + "\n".join(rows) + "\n")  # fmt: skip
    print(f"wrote {args.report}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
