"""A curated mutation run over the code that decides jetgen's results.

Each mutant is one small, plausible mistake in the scheduler, the controller assembly, a
system's law, the comparison, a plant, the fixed-point emitter or its C library.  A mutant
is applied to a copy of the tree (the working tree is never touched); where it changes the
generated C, the copy's ``generated/`` is regenerated first, as ``make generate`` would
(a stale tree is not what should catch a wrong law).  Then the tests that guard that code
run on the copy.  The mutant is *killed* when a test fails, and *survives* when they all
pass; a survivor is either killed by a new test or listed here with the reason it is
equivalent (``equivalent=``).

mutmut would mutate every operator of every module and cannot drive the C templates; a
curated set keeps each run meaningful and the whole campaign under an hour on 2 cores.

    python tools/mutate.py                 # every mutant, report in out/mutate/
    python tools/mutate.py -k crane -j 2   # the mutants whose name matches "crane"
    python tools/mutate.py --rev HEAD --tests-from REV  # score the tests of an older commit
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
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str
    old: str  # must occur exactly once in path
    new: str
    tests: tuple[str, ...]  # pytest arguments: files, node ids or -k expressions
    # systems whose generated C the mutant changes; ALL: every system (templates, emitters)
    regenerate: tuple[str, ...] = ()
    equivalent: str = ""  # why no test can tell it apart, if that is the case


def _t(*tests: str) -> tuple[str, ...]:
    return tuple(f"tests/{t}" for t in tests)


SIL = _t("test_compare_fails.py", "test_sil.py")  # the quick, pointed tests first (-x)
ROBOT = ("unicycle",)
CRANE = ("overhead-crane",)
ALL = ("--all",)
CONTRACT = _t("test_c_contract.py", "test_codegen.py") + SIL

MUTANTS = [
    # -- the comparison -----------------------------------------------------------------------
    Mutant("compare: tolerance 10x looser", "jetgen/compare.py",
           "return self.tolerance is None or self.largest <= self.tolerance",
           "return self.tolerance is None or self.largest <= 10 * self.tolerance",
           SIL + _t("test_pil.py")),
    Mutant("compare: angles not enforced", "jetgen/compare.py",
           "    if signal not in system.compared:\n        return None",
           "    if signal not in system.compared or signal in system.angles:\n        return None",
           SIL + _t("test_pil.py")),
    Mutant("compare: angles not modulo 2 pi", "jetgen/compare.py",
           "            difference = angle_gap(difference)",
           "            difference = difference",
           SIL),
    Mutant("compare: a comparison is always ok", "jetgen/compare.py",
           "        return all(d.ok for d in self.deviations)", "        return True", SIL),
    # -- the scheduler ------------------------------------------------------------------------
    Mutant("scheduler: Hurwitz check accepts a pole at 0", "jetgen/scheduler.py",
           "if np.any(poles.real >= 0):", "if np.any(poles.real > 0):",
           _t("test_scheduler.py", "test_linear2.py", "test_cli.py", "test_c_contract.py")),
    Mutant("scheduler: binomial gains off by one power", "jetgen/scheduler.py",
           "return [-comb(n, j) * k ** (n - j) for j in range(n)]",
           "return [-comb(n, j) * k ** (n - j - 1) for j in range(n)]",
           _t("test_scheduler.py", "test_linear2.py")),
    Mutant("scheduler: the reference drops out of the filter", "jetgen/scheduler.py",
           "error = current - ref[j]",
           "error = current",
           _t("test_scheduler.py", "test_unicycle.py")),
    Mutant("scheduler: an angle output's error read whole", "jetgen/scheduler.py",
           "                    error = wrap_angle(error)", "                    pass",
           _t("test_own_system.py")),
    Mutant("fixed point: an angle's difference sized by its recording",
           "jetgen/codegen/fixemit.py", "if node.op == ca.OP_CONST or i in self.of_angles:",
           "if node.op == ca.OP_CONST:", _t("test_emitters.py")),
    Mutant("controller: a wrapped field that the law reads whole in part is accepted",
           "jetgen/controller.py", "return found[0] if len(found) >= 2 else None",
           "return found[0] if len(found) >= points // 2 else None", _t("test_own_system.py")),
    Mutant("controller: the periodicity check draws at unit scale only", "jetgen/controller.py",
           "            wide = point % 2 == 1", "            wide = False",
           _t("test_own_system.py")),
    Mutant("codegen: the fingerprint leaves out the wrapped fields", "jetgen/codegen/__init__.py",
           "declarations(ctrl.system), json.dumps(list(ctrl.wraps)),",
           "declarations(ctrl.system),", _t("test_own_system.py")),
    Mutant("fixemit: a wrapped field recorded whole", "jetgen/codegen/fixemit.py",
           "                data[key][i] = [principal_angle(v) for v in data[key][i]]",
           "                pass", _t("test_own_system.py")),
    Mutant("sim: an angle output's distance read whole", "jetgen/sim.py",
           "            gap[i] = angle_gap(gap[i])",
           "            pass", _t("test_own_system.py")),
    Mutant("sim: a float C recorded with its angle references whole", "jetgen/sim.py",
           "for values, names in ((X, system.states), (Rf, ctrl.reference_names)):",
           "for values, names in ((X, system.states),):", _t("test_own_system.py")),
    # -- the robot's laws ---------------------------------------------------------------------
    Mutant("blocks: winding counter counts the wrong way", "jetgen/blocks.py",
           'self.jump["kw"] = kw - ca.if_else(', 'self.jump["kw"] = kw + ca.if_else(',
           _t("test_unicycle.py"), ROBOT),
    Mutant("blocks: turn threshold at pi/2", "jetgen/blocks.py",
           "return ca.if_else(step < -math.pi, 1, ca.if_else(step > math.pi, -1, 0))",
           "return ca.if_else(step < -math.pi / 2, 1, ca.if_else(step > math.pi / 2, -1, 0))",
           _t("test_unicycle.py"), ROBOT),
    Mutant("blocks: n3 ignored in the heading error", "jetgen/blocks.py",
           "self.error = (a3 - theta) + TWO_PI * (n3 + _turn(a3 - pa3) + kw)",
           "self.error = (a3 - theta) + TWO_PI * (_turn(a3 - pa3) + kw)",
           _t("test_unicycle.py", "test_fouzy.py"), ROBOT),
    Mutant("blocks: PD tracking with the derivative term's sign flipped", "jetgen/blocks.py",
           "return T_hat - kp * xi - kd * dxi", "return T_hat - kp * xi + kd * dxi",
           _t("test_overhead_crane.py"), CRANE),
    Mutant("unicycle: the heading gain acts with the wrong sign", "jetgen/systems/unicycle.py",
           "u2 = psi - p.kp * error  # (4.21) / (4.27)", "u2 = psi + p.kp * error  # (4.21)",
           _t("test_unicycle.py"), ROBOT),
    Mutant("unicycle: the feedforward psi is dropped", "jetgen/systems/unicycle.py",
           "psi = ca.if_else(singular, 0, psi_raw)", "psi = 0 * psi_raw",
           _t("test_unicycle.py", "test_fouzy.py"), ROBOT),
    Mutant("unicycle: the switching law's fast pole with the wrong root",
           "jetgen/systems/unicycle.py",
           "fast = (k2 - ca.sqrt(ca.fmax(k2**2 + 4 * k1, 0))) / 2",
           "fast = (k2 + ca.sqrt(ca.fmax(k2**2 + 4 * k1, 0))) / 2",
           _t("test_unicycle.py", "test_fouzy.py"), ROBOT),
    Mutant("unicycle: DFL's gamma reset keeps the small gamma", "jetgen/systems/unicycle.py",
           "reset = ca.if_else(small, sign * p.gamma_reset, gamma)", "reset = gamma",
           _t("test_unicycle.py"), ROBOT),
    # -- controller assembly ------------------------------------------------------------------
    Mutant("controller: the Euler step advances by h / 2", "jetgen/controller.py",
           "advanced = self.latch + h * self.dz", "advanced = self.latch + 0.5 * h * self.dz",
           _t("test_controller.py", "test_linear2.py")),
    Mutant("controller: zoh without the held input", "jetgen/controller.py",
           "scheduled = ca.mtimes(Phi, z) + ca.mtimes(Gamma, b)", "scheduled = ca.mtimes(Phi, z)",
           _t("test_controller.py", "test_cli.py")),
    # -- the crane's laws ---------------------------------------------------------------------
    Mutant("crane: smooth floor without its chain-rule term", "jetgen/systems/overhead_crane.py",
           "values[(1, 4)] = at[2] * chi[1] ** 2 + at[1] * chi[2]",
           "values[(1, 4)] = at[1] * chi[2]",
           _t("test_overhead_crane.py", "test_cranes.py"), CRANE),
    Mutant("crane: ratio law aliased to pd", "jetgen/systems/overhead_crane.py",
           '"ratio": T[1] - T2h * rope / rope_h,',
           '"ratio": T[1] - pd_track(T2h, L2 - L2h, dL2 - dL2h, p.kp, p.kd),',
           _t("test_overhead_crane.py"), CRANE),
    Mutant("crane: exact law aliased to pd", "jetgen/systems/overhead_crane.py",
           '"exact": lam - lamh,',
           '"exact": T[1] - pd_track(T2h, L2 - L2h, dL2 - dL2h, p.kp, p.kd),',
           _t("test_overhead_crane.py"), CRANE),
    Mutant("crane: approx law aliased to pd", "jetgen/systems/overhead_crane.py",
           '"approx": T[1] - ((T2h - p.m2 * ddL2h) * rope / rope_h + p.m2 * ddL2h),',
           '"approx": T[1] - pd_track(T2h, L2 - L2h, dL2 - dL2h, p.kp, p.kd),',
           _t("test_overhead_crane.py"), CRANE),
    Mutant("crane: T1 compensation with lambda_hat's lever wrong",
           "jetgen/systems/overhead_crane.py",
           "T1 = T1 - lam * (x1 - L2) + lamh * (x1 - L2h)  # (5.57)",
           "T1 = T1 - lam * (x1 - L2) + lamh * (x1 - L2)  # (5.57)",
           _t("test_overhead_crane.py"), CRANE),
    Mutant("crane: the x2 limit never bites", "jetgen/systems/overhead_crane.py",
           "values[(1, 0)] = ca.fmin(y2, -p.x2_min)", "values[(1, 0)] = y2",
           _t("test_overhead_crane.py"), CRANE),
    # -- the crane builder and SpiderCrane ----------------------------------------------------
    Mutant("cranes: the hanging ring below the load", "jetgen/cranes.py",
           "return y + _value(geo.hanging, p) * force / ca.norm_2(force)",
           "return y - _value(geo.hanging, p) * force / ca.norm_2(force)",
           _t("test_spidercrane.py", "test_cranes.py"), ("spidercrane",)),
    Mutant("cranes: (5.165) without the back-EMF term", "jetgen/cranes.py",
           "    return -(p.R_a * p.r_w / p.Km) * T - p.Km * dL / p.r_w",
           "    return -(p.R_a * p.r_w / p.Km) * T",
           _t("test_spidercrane.py"), ("spidercrane",)),
    Mutant("cranes: a cable may push", "jetgen/cranes.py",
           "                Th = ca.fmin(Th, taut)", "                Th = Th",
           _t("test_spidercrane.py", "test_c_contract.py"), ("spidercrane",)),
    Mutant("cranes: the voltage PD winds a long cable out", "jetgen/cranes.py",
           "u = winch_voltage(Th, dL, p) + p.kp * (L - Lh) + p.kd * (dL - dLh)",
           "u = winch_voltage(Th, dL, p) - p.kp * (L - Lh) + p.kd * (dL - dLh)",
           _t("test_spidercrane.py"), ("spidercrane",)),
    Mutant("spidercrane: the winches have no friction", "jetgen/systems/spidercrane.py",
           "free = (net + ca.if_else(sticking, held_back, sliding)) / masses[i]",
           "free = net / masses[i]",
           _t("test_spidercrane.py")),
    Mutant("spidercrane: the cables push as well as pull", "jetgen/systems/spidercrane.py",
           "tension = ca.if_else(stretch > 0, ca.fmax(p.k_c * stretch + p.c_c * rate, 0), 0)",
           "tension = p.k_c * stretch + p.c_c * rate",
           _t("test_spidercrane.py")),
    Mutant("spidercrane: the controller is on from the start", "jetgen/systems/spidercrane.py",
           "volts = ca.if_else(t >= p.t_on, _sat(u, p.V_max), 0)", "volts = _sat(u, p.V_max)",
           _t("test_spidercrane.py"),
           equivalent="until t_on the winches are braked: no voltage moves them, only the "
                      "coil current at t_on differs (it settles in 6 ms)"),
    Mutant("spidercrane: the winches are not braked before switch-on",
           "jetgen/systems/spidercrane.py",
           "ddell.append(ca.if_else(t >= p.t_on, free, -dell[i] / 5e-3))", "ddell.append(free)",
           _t("test_spidercrane.py")),
    # -- the plants ---------------------------------------------------------------------------
    Mutant("fouzy: the turret torque is ignored", "jetgen/systems/fouzy.py",
           '- q["c_w"] * w + q["tau_turret"]) / inertia', '- q["c_w"] * w) / inertia',
           _t("test_fouzy.py")),
    Mutant("fouzy: measurement noise is ignored", "jetgen/systems/fouzy.py",
           'return np.array([values["noise_pos"], values["noise_pos"], values["noise_head"]])',
           "return np.zeros(3)",
           _t("test_fouzy.py")),
    # -- the C templates ----------------------------------------------------------------------
    Mutant("C double/float: the measurement guard is gone", "templates/controller.c.j2",
           "    if (!{{ c.prefix }}_measurement_ok(m)) {",
           "    if (0 && !{{ c.prefix }}_measurement_ok(m)) {",
           CONTRACT, ALL),
    Mutant("C double/float: the result guard misses the state", "templates/controller.c.j2",
           "    for (i = 0; i < {{ c.states | length }}; ++i) {\n"
           "        acc += z_[i] - z_[i];\n    }",
           "    (void)z_;",
           CONTRACT, ALL),
    Mutant("C double/float: reset does not re-initialize", "templates/controller.c.j2",
           "    return {{ c.prefix }}_init(s, p);\n}",
           "    (void)s;\n    return {{ c.prefix }}_params_ok(p) ? 0 : "
           "{{ c.prefix | upper }}_BAD_PARAMS;\n}",
           CONTRACT, ALL),
    Mutant("C double/float: the result guard misses the commands", "templates/controller.c.j2",
           "    for (i = 0; i < {{ c.inputs | length }}; ++i) {\n"
           "        acc += u_[i] - u_[i];\n    }",
           "    (void)u_;",
           CONTRACT, ALL),
    Mutant("C fixed: saturation is counted but not flagged", "templates/controller_fixed.c.j2",
           "        status |= {{ c.prefix | upper }}_SATURATED;", "        status |= 0;",
           CONTRACT, ALL),
    Mutant("C fixed: a step that divides by zero goes on", "templates/controller_fixed.c.j2",
           "    if ((ctx.div_by_zero | ctx.domain) != 0u) {",
           "    if ((ctx.div_by_zero & 0u) != 0u) {",
           CONTRACT, ALL),
    Mutant("C fixed: reset keeps the old derived_k", "templates/controller_fixed.c.j2",
           "    return {{ c.prefix }}_init(s, p);\n}",
           "    (void)s;\n    (void)p;\n    return 0;\n}",
           CONTRACT, ALL),
    # -- the fixed-point library --------------------------------------------------------------
    Mutant("fixlib: products truncate instead of rounding", "templates/fixlib.h.j2",
           "        half = (uint32_t)1 << (s - 1);\n        lo += half;",
           "        half = 0;\n        lo += half;",
           _t("test_fixlib.py")),
    Mutant("fixlib: rounding shift rounds half down", "templates/fixlib.h.j2",
           "return ((x >> (n - 1)) + 1) >> 1;", "return ((x >> (n - 1))) >> 1;",
           _t("test_fixlib.py")),
    Mutant("fixlib: division by zero saturates the wrong way", "templates/fixlib.h.j2",
           "return a > 0 ? INT32_MAX : (a < 0 ? INT32_MIN : 0);",
           "return a > 0 ? INT32_MIN : (a < 0 ? INT32_MAX : 0);",
           _t("test_fixlib.py")),
    Mutant("fixlib: the sine table is not interpolated", "templates/fixlib.h.j2",
           "    if (index < 256u) {\n        value +=",
           "    if (index > 256u) {\n        value +=",
           _t("test_fixlib.py")),
    Mutant("fixlib: division rounds down", "templates/fixlib.h.j2",
           "q = (n + d / 2u) / d;", "q = n / d;", _t("test_fixlib.py")),
    # -- the fixed-point emitter --------------------------------------------------------------
    Mutant("fixemit: no headroom above the recorded range", "jetgen/codegen/fixemit.py",
           "HEADROOM = 4.0  # two bits", "HEADROOM = 1.0  # two bits",
           _t("test_sil.py", "test_codegen.py"), ALL),
    Mutant("fixemit: binary angles read back at the wrong scale", "jetgen/codegen/fixemit.py",
           "    return q * (2 * math.pi / 2.0**32) if f == TURNS else q / 2.0**f",
           "    return q * (math.pi / 2.0**32) if f == TURNS else q / 2.0**f",
           _t("test_fixlib.py", "test_sil.py", "test_codegen.py"), ALL),
    # -- a user's system, the loops around the C, the command line ---------------------------
    Mutant("flatsys: the declared domain is not drawn from", "jetgen/flatsys.py",
           "                point[k] = rng.uniform(lo, hi)", "                pass",
           _t("test_own_system.py")),
    Mutant("sil: float is given the raw heading", "jetgen/sil.py",
           "                values[i] = principal_angle(values[i])",
           "                values[i] = values[i]",
           _t("test_sil.py")),
    Mutant("sil program: float is given the raw heading", "templates/sil_main.c.j2",
           "(float)remainder({{ src }}, 6.283185307179586)", "(float)({{ src }})",
           _t("test_sil.py")),
    Mutant("codegen: an interrupted regeneration loses the previous C",
           "jetgen/codegen/__init__.py",
           "    except BaseException as exc:  # an OSError, or an interrupt",
           "    except OSError as exc:  # an OSError, or an interrupt",
           _t("test_cli.py")),
    Mutant("sweep: the workers ignore Ctrl-C, and so do the compilers they start",
           "jetgen/sweep.py",
           "                  else (lambda signum, frame: None))  # fmt: skip",
           "                  else signal.SIG_IGN)  # fmt: skip",
           _t("test_sweep.py")),
    Mutant("sweep: a worker whose run swallows its stop runs on", "jetgen/sweep.py",
           "    timer.start()\n", "    timer.cancel()\n", _t("test_sweep.py")),
    Mutant("sweep: a sweep started with SIGINT ignored catches it in its workers",
           "jetgen/sweep.py", "    signal.signal(signal.SIGINT, signal.SIG_IGN if sigint_ignored",
           "    signal.signal(signal.SIGINT, signal.SIG_DFL if sigint_ignored",
           _t("test_sweep.py")),
    Mutant("sweep: a Ctrl-C leaves the runs in flight running", "jetgen/sweep.py",
           "            _stop_workers(pool)\n        raise", "            pass\n        raise",
           _t("test_sweep.py")),
    Mutant("sweep: a stopped worker waits for another run", "jetgen/sweep.py",
           "    except SystemExit:  # stopped, and unwound: the executor would send this back",
           "    except ZeroDivisionError:  # stopped, and unwound",
           _t("test_sweep.py")),
    Mutant("cli: Ctrl-C can fall between the CSV's and the figure's renames", "jetgen/cli.py",
           "        with interrupts.held():  # all of them or none, whenever Ctrl-C comes",
           "        if True:  # all of them or none, whenever Ctrl-C comes",
           _t("test_cli.py")),
    Mutant("sil: the SIL program writes its CSV in place", "jetgen/sil.py",
           "    partial = csv_path.with_name(f\".{csv_path.name}.part\")",
           "    partial = csv_path",
           _t("test_sil.py")),
    Mutant("fixlib: a binary angle of -pi reads beyond -pi", "templates/fixlib.h.j2",
           " + {{ p }}_mul16u(a, 37118u, 20) - (a >> 21);", " + {{ p }}_mul16u(a, 37118u, 20);",
           _t("test_fixlib.py", "test_sil.py"), ("unicycle",)),
    Mutant("flatsys: a scenario sampled otherwise than its C runs", "jetgen/flatsys.py",
           "            if sc.period is not None and abs(sc.period - self.period) > 1e-12:",
           "            if False:", _t("test_own_system.py")),
    Mutant("pil: commands that part from the host's go uncounted", "jetgen/pil.py",
           "        if commands != host_raw or fw_status != int(status):",
           "        if fw_status != int(status):", _t("test_pil.py")),
    Mutant("pil: the M0's struct layout is not checked", "jetgen/pil.py",
           "            if words != [str(v) for v in host]:", "            if False:",
           _t("test_pil.py")),
    Mutant("fingerprint: the system's declarations left out", "jetgen/codegen/__init__.py",
           "                      declarations(ctrl.system), json.dumps(",
           "                      json.dumps(", _t("test_own_system.py")),
    Mutant("names: a parameter may be named as a state", "jetgen/flatsys.py",
           "            if n in taken:\n                article",
           "            if n in taken and kind != \"parameter\":\n                article",
           _t("test_own_system.py")),
    Mutant("declarations: a range need not be an interval", "jetgen/flatsys.py",
           "    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):\n        raise",
           "    if not (math.isfinite(lo) or math.isfinite(hi) or lo < hi):\n        raise",
           _t("test_own_system.py")),
    Mutant("INPUT_RANGE: a binary angle named as beyond its format", "jetgen/sil.py",
           "            if name not in self.edges and self._frac(name) != TURNS \\",
           "            if name not in self.edges \\", _t("test_own_system.py")),
    Mutant("count: one build directory per controller", "jetgen/count.py",
           '    with private_build("count", f"{system_name}-{controller}-{variant}") as work:',
           '    work = Path("build") / "count" / system_name / controller / variant\n    if True:',
           ("tests/test_count.py::test_two_counts_at_once_each_count_their_own_firmware",)),
    Mutant("fixemit: a clamped command held in its scenarios' range", "jetgen/codegen/fixemit.py",
           '        if basis.get(limit) == "declared":',
           '        if False:',
           ("tests/test_codegen.py::test_a_clamped_fixed_command_holds_every_value_its_limit_may_be_given",),
           regenerate=("overhead-crane",)),
    Mutant("mechanics: a mass on links misses the base's motion", "jetgen/mechanics.py",
           "        v2 += 2 * ca.dot(d_base, d_links)\n",
           "",
           _t("test_cranes.py")),
    Mutant("mechanics: a winding link's coupling of the wrong sign", "jetgen/mechanics.py",
           "(dlj * lk * dthk - lj * dthj * dlk)",
           "(lj * dthj * dlk - dlj * lk * dthk)",
           _t("test_cranes.py")),
    Mutant("sweep: a dead worker is a traceback", "jetgen/sweep.py",
           "    except concurrent.futures.process.BrokenProcessPool:",
           "    except ZeroDivisionError:",
           _t("test_sweep.py")),
]


def _files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                         check=True, capture_output=True, text=True).stdout  # fmt: skip
    return [f for f in out.splitlines() if (ROOT / f).is_file()]


def _extract(rev: str, dest: Path, *paths: str) -> None:
    archive = subprocess.run(["git", "archive", rev, *paths], cwd=ROOT, check=True,
                             capture_output=True).stdout  # fmt: skip
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)


def snapshot(dest: Path, rev: str | None, tests_from: str | None) -> None:
    """The tree every mutant starts from: a git revision, or the working tree as it is now
    (taken once, so that edits during a long run do not leak into later mutants)."""
    if rev:
        _extract(rev, dest)
    else:
        for f in _files():
            target = dest / f
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, target)
    if tests_from:
        shutil.rmtree(dest / "tests")
        _extract(tests_from, dest, "tests")
    # The installed package maps jetgen.templates and jetgen.firmware to the top-level
    # folders (pyproject's package-dir); in the copy they must resolve to the copy's own.
    for package in ("templates", "firmware"):
        (dest / "jetgen" / package).symlink_to(Path("..") / package)


def _copy_tree(base: Path, dest: Path) -> None:
    shutil.copytree(base, dest, symlinks=True, dirs_exist_ok=True)
    cache = ROOT / "build" / "cffi"
    if cache.is_dir():  # named by content hash: a mutant's changed C gets a new name
        shutil.copytree(cache, dest / "build" / "cffi", symlinks=True, dirs_exist_ok=True)


def _apply(dest: Path, m: Mutant) -> None:
    path = dest / m.path
    text = path.read_text()
    if text.count(m.old) != 1:
        raise SystemExit(f"mutant {m.name!r}: {m.path} holds its text {text.count(m.old)} times")
    path.write_text(text.replace(m.old, m.new))


@dataclass
class Result:
    mutant: Mutant
    killed: bool
    by: list[str]
    seconds: float
    note: str = ""


def run_mutant(m: Mutant, base: Path, timeout: float) -> Result:
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="jetgen-mutant-") as tmp:
        dest = Path(tmp)
        _copy_tree(base, dest)
        try:
            _apply(dest, m)
        except SystemExit as exc:
            return Result(m, False, [], 0.0, f"not applied: {exc}")
        env = dict(os.environ, PYTHONPATH=str(dest), JETGEN_BUILD=str(dest / "build"))
        for system in m.regenerate:
            gen = subprocess.run([sys.executable, "-m", "jetgen", "generate", system],
                                 cwd=dest, env=env, capture_output=True, text=True)  # fmt: skip
            if gen.returncode != 0:  # refused by generation itself (its checks or its
                # range-recording closed loops), not by a test: reported apart
                line = (gen.stderr.strip().splitlines() or ["?"])[-1]
                return Result(m, True, [f"jetgen generate {system}: {line}"],
                              time.monotonic() - start, "refused by generate")  # fmt: skip
        tests = [t for t in m.tests if (dest / t.split("::")[0]).exists()]  # older trees
        if not tests:
            return Result(m, False, [], 0.0, "no test of this mutant exists in the tree")
        cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
               "-rf", *tests]  # fmt: skip
        try:
            run = subprocess.run(cmd, cwd=dest, env=env, capture_output=True, text=True,
                                 timeout=timeout)  # fmt: skip
        except subprocess.TimeoutExpired:  # neither caught nor shown to survive
            return Result(m, False, [], time.monotonic() - start, f"timed out after {timeout:g} s")
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", run.stdout, flags=re.M)
    if run.returncode not in (0, 1):  # a usage or collection error is not a caught mutant
        tail = (run.stdout.strip().splitlines() or ["?"])[-1]
        return Result(m, False, failed, time.monotonic() - start,
                      f"pytest exit {run.returncode}: {tail}")  # fmt: skip
    return Result(m, run.returncode == 1, failed, time.monotonic() - start)


def _guarded(m: Mutant, base: Path, timeout: float) -> Result:
    """run_mutant, with any failure of the runner itself a row instead of a lost run."""
    try:
        return run_mutant(m, base, timeout)
    except Exception as exc:  # noqa: BLE001 - reported, and the campaign goes on
        return Result(m, False, [], 0.0, f"runner error: {type(exc).__name__}: {exc}")


def report(results: list[Result], label: str) -> str:
    killed = sum(r.killed for r in results)
    by_generate = sum(r.killed and r.note == "refused by generate" for r in results)
    equivalent = [r for r in results if not r.killed and not r.note and r.mutant.equivalent]
    errors = [r for r in results if not r.killed and r.note]
    scored = len(results) - len(equivalent) - len(errors)
    lines = [f"# Mutation run ({label})", "",
             f"Killed {killed} of {scored} non-equivalent mutants "
             f"(score {100 * killed / max(scored, 1):.0f} %; {by_generate} of the kills by "
             f"jetgen generate's own checks); {len(equivalent)} equivalent, "
             f"{len(errors)} not run.", "",
             "| mutant | result | killed by | s |", "|---|---|---|---|"]  # fmt: skip
    for r in results:
        if r.killed:
            state = "killed" if not r.note else "refused by generate"
        elif r.note:
            state = "not run"
        else:
            state = "equivalent" if r.mutant.equivalent else "**SURVIVED**"
        by = ", ".join(r.by[:2]) or r.note or r.mutant.equivalent
        lines.append(f"| {r.mutant.name} | {state} | {by} | {r.seconds:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-k", default="", help="only mutants whose name matches this regex")
    ap.add_argument("-j", "--jobs", type=int, default=max(1, (os.cpu_count() or 2) // 2))
    ap.add_argument("--rev", help="mutate this git revision (default: the working tree)")
    ap.add_argument("--tests-from", help="take tests/ from this git revision")
    ap.add_argument("--timeout", type=float, default=1200.0, help="seconds per mutant")
    ap.add_argument("--out", default="out/mutate")
    ap.add_argument("--list", action="store_true", help="list the mutants and stop")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if re.search(args.k, m.name, flags=re.I)]
    if args.list:
        for m in chosen:
            print(f"{m.name}  ({m.path}; {' '.join(m.tests)})")
        return 0
    if not chosen:
        print(f"no mutant matches {args.k!r}", file=sys.stderr)
        return 2
    absent = []
    for m in chosen:  # fail fast on a mutant whose text has drifted
        if args.rev:  # an older revision may not have the code a mutant changes yet
            shown = subprocess.run(["git", "show", f"{args.rev}:{m.path}"], cwd=ROOT,
                                   capture_output=True, text=True)  # fmt: skip
            if shown.returncode != 0 or shown.stdout.count(m.old) != 1:
                absent.append(m)
            continue
        text = (ROOT / m.path).read_text()
        if text.count(m.old) != 1:
            print(f"mutant {m.name!r}: {m.path} holds its text {text.count(m.old)} times",
                  file=sys.stderr)  # fmt: skip
            return 2
    for m in absent:
        print(f"not in {args.rev}: {m.name}", flush=True)
    chosen = [m for m in chosen if m not in absent]
    results: list[Result] = []
    with tempfile.TemporaryDirectory(prefix="jetgen-mutate-base-") as base_dir:
        base = Path(base_dir)
        snapshot(base, args.rev, args.tests_from)
        with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
            futures = [pool.submit(_guarded, m, base, args.timeout) for m in chosen]
            for n, fut in enumerate(concurrent.futures.as_completed(futures), 1):
                r = fut.result()
                results.append(r)
                state = "killed" if r.killed else ("SURVIVED" if not r.note else "ERROR")
                print(f"[{n}/{len(chosen)}] {state:<8} {r.mutant.name} ({r.seconds:.0f} s)"
                      f"{' by ' + r.by[0] if r.by else ''} {r.note}".rstrip(), flush=True)
    results.sort(key=lambda r: chosen.index(r.mutant))
    label = "-".join(x for x in (args.rev, args.tests_from and "tests-" + args.tests_from) if x)
    text = report(results, f"tree {args.rev or 'as is'}, tests of {args.tests_from or 'it'}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    slug = re.sub(r"[^a-z0-9]+", "-", args.k.lower()).strip("-")
    name = "report-" + (label or "tree") + (f"-{slug}" if slug else "") + ".md"
    (out / name).write_text(text)
    print(text)
    print(f"written to {out / name}")
    survivors = [r for r in results if not r.killed and not r.note and not r.mutant.equivalent]
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
