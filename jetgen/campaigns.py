"""``make campaigns``: the thesis's robustness studies, each a ``jetgen sweep`` campaign.

``python -m jetgen.campaigns [OUT] [--only NAME] [--workers N] [--dask ADDRESS]`` writes, for
each campaign, ``OUT/NAME.csv`` (one row per run), ``OUT/NAME.png`` (the converged region or
the histograms) and a summary of all of them in ``OUT/summary.md`` (default OUT:
out/campaigns).
"""

from __future__ import annotations

import sys
import time
from typing import NamedTuple

from .cli import _jobs, module_entry, output_directory
from .errors import JetgenError
from .sweep import Campaign, Grid, Random, execute, plot


class Study(NamedTuple):
    """A campaign of the thesis: what it sweeps, the thesis figure or table it stands for."""

    what: str
    campaign: Campaign
    figure: str


def _c(figure, system, controller, scenario, fixed=(), grids=(), randoms=(), samples=1,
       what="", tol=1e-3):  # fmt: skip
    return Study(what, Campaign(system=system, controller=controller, scenario=scenario,
                                fixed=tuple(fixed), grids=tuple(Grid.parse(g) for g in grids),
                                randoms=tuple(Random.parse(r) for r in randoms),
                                samples=samples, seed=1, tol=tol), figure)  # fmt: skip


# A constant disturbance leaves a tracking error on a moving reference (JSC holds it near
# delta / kp): there, converged asks for 5 cm, and the errors themselves are the comparison.
TRACKING = 0.05


NOISE = ("noise_pos=uniform:0:0.002", "noise_head=uniform:0:0.004")
CAMPAIGNS = {
    # Fig. 3.8: the perturbed linear plant A_p[2,2] = c, static state feedback against JSC
    "fig3_8_state_feedback": _c("Fig. 3.8", "linear2", "state-feedback", "nominal", [("k", "1")],
                                ["c=-4:10:141"], what="Fig. 3.8, state feedback (3.59) over c"),
    "fig3_8_jsc_kp5": _c("Fig. 3.8", "linear2", "jsc", "nominal", [("kp", "5")], ["c=-4:10:141"],
                         what="Fig. 3.8, JSC with kp = 5 over c"),
    "fig3_8_jsc_kp10": _c("Fig. 3.8", "linear2", "jsc", "nominal", [("kp", "10")], ["c=-4:10:141"],
                          what="Fig. 3.8, JSC with kp = 10 over c"),
    # The robot under a constant disturbance on its rotation (the delta of (4.25))
    "robot_table4.1_jsc_delta": _c("Table 4.1", "unicycle", "jsc", "table4.1", (), ["delta=0:3:13"],
                                   what="Table 4.1, JSC over delta"),
    "robot_table4.1_dfl_delta": _c("Table 4.1", "unicycle", "dfl", "table4.1", (), ["delta=0:3:13"],
                                   what="Table 4.1, DFL over delta"),
    "robot_table4.6_jsc_delta": _c("Table 4.6", "unicycle", "jsc", "table4.6", (), ["delta=0:3:13"],
                                   what="Table 4.6 (circle), JSC over delta", tol=TRACKING),
    "robot_table4.6_dfl_delta": _c("Table 4.6", "unicycle", "dfl", "table4.6", (), ["delta=0:3:13"],
                                   what="Table 4.6 (circle), DFL over delta", tol=TRACKING),
    # Fouzy at 100 Hz: the turret's torque and measurement noise, Monte-Carlo
    "robot_table4.9_jsc_mc": _c("Table 4.9", "unicycle", "jsc", "table4.9", (), (),
                                ["tau_turret=uniform:0:1", *NOISE], samples=200,
                                what="Table 4.9 on Fouzy, JSC: turret torque and noise"),
    "robot_table4.9_dfl_mc": _c("Table 4.9", "unicycle", "dfl", "table4.9", (), (),
                                ["tau_turret=uniform:0:1", *NOISE], samples=200,
                                what="Table 4.9 on Fouzy, DFL: turret torque and noise"),
    # The overhead crane: the hoist inertia and the initial chi2 rate (Figs 5.11-5.12), and
    # the trolley's friction for JSC's T2 laws against DFL
    "crane_m2_dchi2": _c("Figs 5.11-5.12", "overhead-crane", "jsc", "table5.3", (),
                         ["m2=0:20:9", "dchi2_0=-8:0:9"],
                         what="Figs 5.11-5.12, JSC (5.138) over m2 and dchi2(0)"),
    "crane_m2_dchi2_approx": _c("Figs 5.11-5.12", "overhead-crane", "jsc", "table5.3",
                                [("t2", "approx")], ["m2=0:20:9", "dchi2_0=-8:0:9"],
                                what="Figs 5.11-5.12, JSC (5.137) over m2 and dchi2(0)"),
    "crane_friction_jsc_pd": _c("Table 5.2", "overhead-crane", "jsc", "table5.2", [("t2", "pd")],
                                ["delta=0:3:7"], what="Table 5.2, JSC with T2 (5.138) over delta",
                                tol=TRACKING),
    "crane_friction_jsc_ff": _c("Table 5.2", "overhead-crane", "jsc", "table5.2", [("t2", "ff")],
                                ["delta=0:3:7"], what="Table 5.2, JSC with T2 (5.53) over delta",
                                tol=TRACKING),
    "crane_friction_dfl": _c("Table 5.2", "overhead-crane", "dfl", "table5.2", (), ["delta=0:3:7"],
                             what="Table 5.2, DFL over delta", tol=TRACKING),
    # SpiderCrane on its laboratory-like plant: the winches' break-away friction (Fig. 5.14)
    "spidercrane_winch_friction_jsc": _c("Fig. 5.14", "spidercrane", "jsc", "stabilize", (),
                                         ["u_stick=0:1.2:7"], tol=TRACKING,
                                         what="SpiderCrane, JSC over the winch friction"),
    "spidercrane_winch_friction_dfl": _c("Fig. 5.14", "spidercrane", "dfl", "stabilize", (),
                                         ["u_stick=0:1.2:7"], tol=TRACKING,
                                         what="SpiderCrane, DFL over the winch friction"),
}


@module_entry("python -m jetgen.campaigns", __doc__.split("\n")[0])
def main(ap, argv: list[str] | None) -> int:
    ap.add_argument("out", nargs="?", default="out/campaigns")
    ap.add_argument("--only", action="append", metavar="NAME", help="this campaign only "
                    "(repeatable)")  # fmt: skip
    ap.add_argument("--workers", type=_jobs, default=None, metavar="N")
    ap.add_argument("--dask", default=None, metavar="ADDRESS")
    args = ap.parse_args(argv)
    unknown = [n for n in args.only or () if n not in CAMPAIGNS]
    if unknown:
        raise JetgenError(f"no campaign {unknown[0]!r} (one of {', '.join(CAMPAIGNS)})")
    out = output_directory(args.out)
    summary = ["# Campaigns", "", f"Written by `make campaigns` on {time.strftime('%Y-%m-%d')}.",
               ""]  # fmt: skip
    for name in args.only or CAMPAIGNS:
        what, campaign, _ = CAMPAIGNS[name]
        print(f"campaigns: {name}: {what}", file=sys.stderr, flush=True)
        result = execute(campaign, workers=args.workers, dask=args.dask,
                         csv_path=out / f"{name}.csv", progress=sys.stderr.isatty())  # fmt: skip
        plot(result, out / f"{name}.png")
        summary += [f"## {name}: {what}", "", "```", *result.summary(), "```", "",
                    f"![{name}]({name}.png)", ""]  # fmt: skip
    (out / "summary.md").write_text("\n".join(summary))
    print(f"campaigns: {out / 'summary.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
