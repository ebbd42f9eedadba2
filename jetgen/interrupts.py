"""Ctrl-C held over the few instructions that must happen together.

A file set renamed into place (a CSV and its figure, the previous C moved aside and the new
one put there) is whole only if no interrupt falls between its renames: SIGINT is blocked
for them and delivered, as the KeyboardInterrupt it always was, once they are done.
"""

from __future__ import annotations

import contextlib
import signal
import threading


@contextlib.contextmanager
def held():
    """Block SIGINT in this thread for the block (where the platform can; elsewhere, and in
    a thread that is not the main one, which never takes it, a no-op)."""
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    mask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        mask(signal.SIG_UNBLOCK, {signal.SIGINT})  # a Ctrl-C meanwhile is raised here
