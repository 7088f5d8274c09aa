"""A wall-clock limit on a block of Python (a policy's plan), for the trial that runs it only."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager


class TimeLimitExceeded(Exception):
    pass


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise TimeLimitExceeded in the block after `seconds` (SIGALRM: main thread only; work
    inside a C call is interrupted when it returns to Python). Elsewhere, or when the alarm
    could not fire, the block's duration is checked when it ends. 0 or less: no limit."""
    if seconds <= 0:
        yield
        return
    t0 = time.perf_counter()
    armed = threading.current_thread() is threading.main_thread()
    if armed:
        def on_alarm(signum, frame):  # noqa: ARG001
            raise TimeLimitExceeded

        previous = signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        if armed:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
    if time.perf_counter() - t0 > seconds:
        raise TimeLimitExceeded
