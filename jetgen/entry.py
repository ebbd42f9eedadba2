"""The ``jetgen`` program.

The command line imports CasADi and numpy, about half a second in which a Ctrl-C used to
end in a traceback; here it is the one line, and the end by SIGINT, of any other interrupt.
This module itself imports nothing but the standard library.
"""

from __future__ import annotations

import os
import signal
import sys


def end_by_sigint() -> None:
    """End as SIGINT ends a program, so that a shell's loop around it stops too (an exit
    status of 130 would not)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader gone, a stream closed: nothing to keep
            pass
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    os.kill(os.getpid(), signal.SIGINT)  # (where that does not end it: exit status 130)


def main() -> int:
    try:
        from .cli import main as command_line
    except KeyboardInterrupt:
        print("jetgen: interrupted", file=sys.stderr)
        end_by_sigint()
        return 130
    return command_line()
