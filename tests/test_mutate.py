"""make mutate stays runnable: a mutant whose text has drifted stops the whole campaign at
its start (two did, unnoticed, after the templates were braced), so make test checks them."""

import importlib.util
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _mutate():
    spec = importlib.util.spec_from_file_location("mutate", ROOT / "tools" / "mutate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("mutate", module)  # (its dataclasses look their module up)
    spec.loader.exec_module(module)
    return module


def test_every_mutant_changes_text_its_file_holds_once_and_names_tests_that_exist():
    mutate = _mutate()
    names = [m.name for m in mutate.MUTANTS]
    assert len(names) == len(set(names))
    for m in mutate.MUTANTS:
        assert (ROOT / m.path).read_text().count(m.old) == 1, m.name
        assert m.new != m.old, m.name
        for test in m.tests:
            if test.startswith("-"):
                continue
            path, _, node = test.partition("::")
            assert (ROOT / path).is_file(), (m.name, test)
            if node:
                assert re.search(rf"def {re.escape(node.split('[')[0])}\(",
                                 (ROOT / path).read_text()), (m.name, test)  # fmt: skip
