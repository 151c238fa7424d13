"""The demo: record a test on the virtual lab into OUTDIR (``make demo``).

Usage: ``python -m acquire.demo OUTDIR`` runs ``acquire --sim --out
OUTDIR/session.h5`` and exits with its status.
"""
from __future__ import annotations

import sys
from pathlib import Path

from fullfield.acquire.cli import main as acquire_main

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Run the demo; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments without the program name: exactly one,
        OUTDIR (created if missing), where ``session.h5`` is written; None:
        ``sys.argv[1:]``. Anything else prints the usage and returns 2.

    Returns
    -------
    int
        The exit status: that of ``acquire --sim`` (0 on success), or 2 for a wrong usage.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) != 1 or argv[0].startswith("-"):
        print("usage: python -m acquire.demo OUTDIR", file=sys.stderr)
        return 2
    out = Path(argv[0])
    out.mkdir(parents=True, exist_ok=True)
    return acquire_main(["--sim", "--out", str(out / "session.h5")])


if __name__ == "__main__":
    sys.exit(main())
