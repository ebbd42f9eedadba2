"""make test's short pass of ``make fuzz``: every generated controller under libFuzzer with
AddressSanitizer and UndefinedBehaviorSanitizer (recovery off), from its committed seeds
(closed-loop samples) over mutated measurements, parameters and state bytes.  A finding is
a sanitizer report, a crash, a refused init that step does not refuse, or a non-finite
command or state under a status free of error bits.  ``make fuzz`` runs 10^6 executions
per controller."""

import shutil

import pytest

from jetgen.codegen import all_targets, default_out
from jetgen.errors import JetgenError
from jetgen.fuzz import ROOT, build, fuzz

RUNS = 2000
TARGETS = all_targets()


@pytest.mark.parametrize("system_name, controller, variant", TARGETS,
                         ids=["/".join(t) for t in TARGETS])  # fmt: skip
def test_the_fuzzer_finds_nothing(system_name, controller, variant):
    result = fuzz(system_name, controller, variant, runs=RUNS)
    assert result.ok, result.report
    assert result.runs == RUNS


def test_the_fuzzer_reports_a_step_that_lets_nan_through_with_an_ok_status(tmp_path):
    """The harness is not blind: the robot's double C with its finiteness guards removed
    passes a NaN measurement on to the command under status 0, and the fuzzer says so."""
    source = default_out("unicycle", "jsc", "double", ROOT)
    copy = default_out("unicycle", "jsc", "double", tmp_path)
    shutil.copytree(source, copy)
    c = copy / "unicycle_jsc_double.c"
    text = c.read_text()
    for guard in ("if (!unicycle_jsc_double_measurement_ok(m)) {",
                  "if (!(acc == 0.0) || !(st_[0] >= 0.0 && st_[0] <= 65535.0)) {"):  # fmt: skip
        assert guard in text
        text = text.replace(guard, "if (0) {")
    c.write_text(text)
    result = fuzz("unicycle", "jsc", "double", runs=200000, root=tmp_path)
    assert not result.ok and "deadly signal" in result.report


def test_the_fuzz_targets_are_built_where_jetgen_build_says(tmp_path, monkeypatch):
    """Under $JETGEN_BUILD/fuzz like every other build (they went to the package's own
    build/fuzz whatever it said), and a build root that is a file is refused in one line."""
    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path / "builds"))
    binary = build("linear2", "state-feedback", "double")
    assert binary.is_file() and binary.parent.parent == tmp_path / "builds" / "fuzz"
    (tmp_path / "a-file").write_text("")
    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path / "a-file"))
    with pytest.raises(JetgenError, match="is a file, not a directory"):
        build("linear2", "state-feedback", "float")
