"""Stopping a run cleanly on Ctrl-C (SIGINT) or SIGTERM.

The handlers only raise a flag: the run checks it between results, stops submitting,
cancels what is queued, stops the workers, writes what finished and the summary, and
exits 128 + the signal number (130, 143), as a shell reports a job stopped by it. A
second signal while it does so exits at once with the same status (the pool workers
watch the run and exit with it; every written file is whole).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Stop:
    """Whether, and by which signal, the run was asked to stop.

    >>> s = Stop(); s.is_set(), s.exit_status
    (False, None)
    >>> s.set(signal.SIGTERM); s.is_set(), s.name, s.exit_status
    (True, 'SIGTERM', 143)
    """

    def __init__(self):
        self.signum: int | None = None
        self._event = threading.Event()

    def set(self, signum: int) -> None:
        self.signum = signum
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    @property
    def name(self) -> str | None:
        return None if self.signum is None else signal.Signals(self.signum).name

    @property
    def exit_status(self) -> int | None:
        return None if self.signum is None else 128 + self.signum


@contextmanager
def stop_on_signals():
    """A :class:`Stop` raised by SIGINT and SIGTERM while the block runs (main thread
    only; elsewhere a flag no signal raises). The previous handlers come back after."""
    stop = Stop()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, frame):
        if stop.is_set():  # asked twice: do not wait for the clean-up
            print(f"graspq: {signal.Signals(signum).name} again: exiting now", file=sys.stderr, flush=True)
            os._exit(128 + stop.signum)
        stop.set(signum)

    previous = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
