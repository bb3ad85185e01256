"""Process set-up shared by the robot's gate and sim-robot processes and the experiment grid's workers.

Imports only the standard library: the safety gate loads it without importing torch.
"""

import ctypes
import signal
import sys

__all__ = ["set_parent_death_signal"]


def set_parent_death_signal(sig: int = signal.SIGTERM) -> None:
    """Ask Linux to send ``sig`` to this process when its parent dies (``prctl(PR_SET_PDEATHSIG)``; no-op elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, int(sig), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except OSError:  # pragma: no cover
        pass
