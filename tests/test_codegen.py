"""C export: generation, byte-identical regeneration, and the compile gates."""

import filecmp
import re
import shutil
import subprocess
import sys
from pathlib import Path

from jetgen import systems
from jetgen.cli import main
from jetgen.codegen import VARIANTS, all_targets, default_out, generate, prefix_of

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
README = (ROOT / "README.md").read_text()


def test_generate_all_covers_every_controller_of_every_system_in_both_variants():
    expected = {(s, c, v) for s in systems.names() for c in systems.get(s).controller_names()
                for v in ("double", "float", "fixed")}  # fmt: skip
    assert set(all_targets()) == expected
    assert {"unicycle", "linear2", "chain3"} <= {s for s, _, _ in expected}
    for s, c, v in expected:
        prefix = prefix_of(systems.get(s), c, v)
        for name in (f"{prefix}.h", f"{prefix}.c", f"{prefix}_scenarios.h", f"{prefix}.cdef"):
            assert (GENERATED / s / c / v / name).is_file(), f"{s}/{c}/{v}/{name} not committed"


def test_regeneration_is_byte_identical_to_the_committed_tree(tmp_path, capsys):
    """One fresh generation, in this process, against the tree committed from another: equal
    bytes are both "current" and "deterministic across processes" (no hash-order or
    address dependence).  make check-generated is the same check with a friendlier message.
    No shipped system has a field or parameter its fixed-point format holds coarsely."""
    assert main(["generate", "--all", "--root", str(tmp_path)]) == 0
    said = capsys.readouterr().out
    assert said.count("generated ") >= len(all_targets()) and "held coarsely" not in said, said
    for s, c, v in all_targets():
        fresh = default_out(s, c, v, tmp_path)
        committed = GENERATED / s / c / v
        names = sorted(p.name for p in fresh.iterdir())
        assert names == sorted(p.name for p in committed.iterdir())
        _, mismatch, errors = filecmp.cmpfiles(fresh, committed, names, shallow=False)
        assert not mismatch and not errors, f"generated/{s}/{c}/{v} is stale: make generate"


def test_a_clamped_fixed_command_holds_every_value_its_limit_may_be_given():
    """A command clamped to a limit whose range is declared (a numeric limit: [0, 2 x it])
    holds that whole range, not the range its scenarios ran: the overhead crane's DFL held
    T1 within 128 N of the 1000 N it declares, and a heavier load or a stronger gust than the
    scenarios' saturated it there."""
    checked = []
    for name, controller, variant in all_targets():
        system = systems.get(name)
        if variant != "fixed" or not system.limits:
            continue
        prefix = prefix_of(system, controller, variant)
        header = (default_out(name, controller, variant, ROOT) / f"{prefix}.h").read_text()
        ctrl = system.build_controller(controller)
        for u in system.limits:
            declared = system.declared_range(system.limit_param(u), ctrl)
            if declared is None:  # a limit parameter of recorded values (the robot's w_max)
                continue
            q = int(re.search(rf"#define \w+_Q_{u} (\d+) ", header).group(1))
            q_limit = int(re.search(rf"#define \w+_Q_{system.limit_param(u)} (\d+) ",
                                    header).group(1))  # fmt: skip
            assert 2.0 ** (31 - q) >= declared[1][1], (name, controller, u, q, declared)
            assert q <= q_limit, (name, controller, u, q, q_limit)  # holds what the field may
            checked.append((name, controller, u))
    assert ("overhead-crane", "dfl", "T1") in checked and len(checked) >= 10, checked


def test_the_float_variant_is_float_all_the_way():
    for s, c, _ in all_targets():
        text = (default_out(s, c, "float", ROOT)
                / f"{prefix_of(systems.get(s), c, 'float')}.c").read_text()  # fmt: skip
        assert "double" not in text
        for fn in ("sin(", "cos(", "atan2(", "sqrt(", "floor("):
            assert f" {fn}" not in text and f"({fn}" not in text


def test_bad_generate_input_exits_2_and_leaves_previous_output_intact(tmp_path, capsys):
    target = tmp_path / "out"
    assert main(["generate", "linear2", "--controller", "jsc", "--variant", "double",
                 "--out", str(target)]) == 0  # fmt: skip
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    capsys.readouterr()
    cases = [
        (["generate", "nosuch"], "unknown system"),
        (["generate", "linear2", "--variant", "quad"], "invalid choice"),
        (["generate", "linear2", "--controller", "pid"], "no controller 'pid'"),
        (["generate", "linear2", "--out", str(target)], "--out needs one --controller"),
        (["generate"], "needs a SYSTEM or --all"),
    ]
    for args, fragment in cases:
        assert main(args) == 2
        err = capsys.readouterr().err
        assert fragment in err and err.count("\n") == 1
    # An output directory that cannot be written: its parent is a file.
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["generate", "linear2", "--controller", "jsc", "--variant", "double",
                 "--out", str(blocker / "sub")]) == 2  # fmt: skip
    assert "cannot write" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before


def test_generation_replaces_a_directory_whole(tmp_path):
    """What was built from the C goes with it; a file of the user's is refused, not lost
    (tests/test_cli.py: generate --out)."""
    target = tmp_path / "gen"
    generate("linear2", "jsc", "double", target)
    (target / "linear2_jsc_double.o").write_text("left over")
    generate("linear2", "jsc", "double", target)
    assert not (target / "linear2_jsc_double.o").exists()
    assert sorted(p.name for p in target.iterdir()) == sorted(
        p.name for p in (GENERATED / "linear2" / "jsc" / "double").iterdir()
    )


def test_the_fixed_variant_has_no_float_or_double_anywhere():
    for s, c, _ in all_targets():
        directory = default_out(s, c, "fixed", ROOT)
        for path in directory.iterdir():
            if path.suffix in (".c", ".h"):
                text = path.read_text()
                assert "float" not in text and "double" not in text, path
                assert "math.h" not in text, path


def test_the_cli_offers_the_variants_the_emitters_implement():
    out = subprocess.run([sys.executable, "-m", "jetgen", "generate", "--help"],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    offered = re.search(r"--variant \{([a-z,]+)\}", out)
    assert offered and offered.group(1).split(",") == list(VARIANTS)
    for variant in VARIANTS:
        assert variant in README.split("## ")[0]  # named in the README's introduction


def test_make_setup_provides_the_cross_compiler_and_clang():
    assert shutil.which("arm-none-eabi-gcc") and shutil.which("clang")
