"""examples/arm.py: a user's arm whose model comes from its masses, taken to the board."""

import re
import shutil
from pathlib import Path

from jetgen.cli import main

ARM = Path(__file__).resolve().parents[1] / "examples" / "arm.py"


def _cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def test_the_arm_from_its_masses_runs_in_fixed_point_within_tolerance_in_1600_instructions(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """Its flat maps are checked against the model (both from one Mechanism) when the law is
    built; the fixed C follows Python to the tolerance the file claims on both scenarios; and
    its step on the M0 is 1578 instructions where the masses' positions given to point_mass
    take 4342 (cos^2 + sin^2 left in the kinetic energy)."""
    monkeypatch.chdir(tmp_path)
    shutil.copy(ARM, tmp_path / "arm.py")
    _cli(capsys, "generate", "arm.py", "--variant", "fixed")
    for scenario in ("wave", "lift"):
        out = _cli(capsys, "compare", "arm.py", "--scenario", scenario, "--variant", "fixed")
        for joint in ("q1", "q2", "dq1", "dq2"):
            assert re.search(rf"\n  {joint} +max \|C - Python\| = \S+ +tolerance 1e-03 +ok", out)
    out = _cli(capsys, "count", "arm.py", "--variant", "fixed", "--samples", "50")
    worst = int(re.search(r"jetgen\s+worst\s+(\d+)", out).group(1))
    assert 1000 < worst <= 1600, out
