import subprocess
from pathlib import Path

import pytest

from jetgen import systems

REPOSITORY = Path(__file__).resolve().parents[1]


@pytest.fixture(params=systems.names())
def any_system(request):
    """Every system jetgen ships."""
    return systems.get(request.param)


def _changed() -> set[str] | None:
    """The working tree's files that git sees new (ignored ones aside: build/, out/) and those
    it sees changed under generated/, or None outside a git checkout.  (A file of the tree
    edited while the tests run is the developer's, not a test's.)"""
    def git(*args: str) -> subprocess.CompletedProcess | None:
        try:
            return subprocess.run(["git", "--no-optional-locks", *args], cwd=REPOSITORY,
                                  capture_output=True, text=True, timeout=60)  # fmt: skip
        except (OSError, subprocess.TimeoutExpired):
            return None

    top = git("rev-parse", "--show-toplevel")  # this checkout's, not one that encloses it
    if top is None or top.returncode != 0 or Path(top.stdout.strip()).resolve() != REPOSITORY:
        return None
    done = git("status", "--porcelain", "--untracked-files=all")
    if done is None or done.returncode != 0:
        return None
    return {line for line in done.stdout.splitlines()
            if line.startswith("??") or line[3:].startswith("generated/")}


def pytest_sessionstart(session):
    if not hasattr(session.config, "workerinput"):  # the process that started the run
        session.config._jetgen_tree = _changed()


def pytest_sessionfinish(session, exitstatus):
    """A test writes under its tmp_path or the build directory, never into the repository:
    one that generated a user's C into the current directory (the repository's root, where
    pytest runs) put generated/car into a commit.  Checked once, by the process that started
    the run (not by each xdist worker)."""
    if hasattr(session.config, "workerinput"):
        return
    before, after = session.config._jetgen_tree, _changed()
    if before is None or after is None or after <= before:
        return
    written = sorted(after - before)
    writer = session.config.get_terminal_writer()
    writer.line()
    writer.line("the test run wrote into the repository: " + ", ".join(written), red=True)
    if session.exitstatus == pytest.ExitCode.OK:  # a worse status stands
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
