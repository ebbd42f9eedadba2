"""Ctrl-C held over the few instructions that must happen together.

A file set renamed into place (a CSV and its figure, the previous C moved aside and the new
one put there) is whole only if no interrupt falls between its renames, and a pool's
workers are all known only once they are started.  For such a block the interrupt is
recorded instead of raised, and raised (as the KeyboardInterrupt it always was) once the
block is done.  The handler is swapped, not the signal mask: CPython runs its handlers in
the main thread whichever thread the kernel gives the signal to, so a mask blocked in one
thread (while tqdm's or a pool's thread has it open) holds nothing.  A child forked in the
block keeps the recording handler until it sets its own.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading


@contextlib.contextmanager
def held():
    """Hold SIGINT for the block (in the main thread; in another, which cannot set a
    handler and never runs one, a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: came.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if came and callable(previous):
            previous(signal.SIGINT, None)  # by default: KeyboardInterrupt, here
        elif came and previous == signal.SIG_DFL:
            os.kill(os.getpid(), signal.SIGINT)
