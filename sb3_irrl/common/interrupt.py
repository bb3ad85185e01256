"""Ctrl-C deferral: the first SIGINT only asks a loop to stop at its next safe point, a second one stops at once."""

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

__all__ = ["defer_sigint"]


@contextmanager
def defer_sigint(request_stop: Callable[[], None]) -> Iterator[bool]:
    """
    Within the block, the first Ctrl-C calls ``request_stop`` instead of raising; the second raises
    ``KeyboardInterrupt`` at once.

    Installed only in the main thread and only over Python's default SIGINT handler (somebody else's handler
    is left alone); the previous handler is restored on exit.

    :param request_stop: called on the first Ctrl-C (sets the caller's flag, checked at its safe point)
    :return: (as the value of the ``with``) whether the deferral was installed
    """
    installed = (
        threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    if not installed:
        yield False
        return
    requested = False

    def handler(signum: int, frame: FrameType | None) -> None:
        nonlocal requested
        if requested:  # second Ctrl-C: stop now
            raise KeyboardInterrupt
        requested = True
        request_stop()

    previous: Callable[..., Any] | int | None = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, handler)
    try:
        yield True
    finally:
        signal.signal(signal.SIGINT, previous)
