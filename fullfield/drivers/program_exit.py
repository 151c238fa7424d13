"""How the command-line programs end: with their status, Ctrl-C ignored once their work is over."""
from __future__ import annotations

import signal
import sys
from typing import NoReturn

__all__ = ["exit_with"]


def exit_with(status: int) -> NoReturn:
    """Exit the process with `status`, ignoring Ctrl-C from here on.

    By now the run has finished or stopped and said so, and its files are in place. The
    interpreter's teardown puts back the default action of SIGINT, so a Ctrl-C during it (it
    takes a while with numba, scipy and matplotlib loaded) would end the process by the signal:
    no word said, and a status that hides how the run ended.

    Parameters
    ----------
    status : int
        The program's exit status.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(status)
