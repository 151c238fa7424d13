"""The demo: record a test on the virtual lab into OUTDIR (``make demo``).

Usage: ``python -m acquire.demo OUTDIR`` runs ``acquire --sim --out
OUTDIR/session.h5`` and exits with its status.
"""
from __future__ import annotations

import sys
from pathlib import Path

from acquire.cli import main as acquire_main


def main(argv: list[str] | None = None) -> int:
    """Run the demo; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) != 1 or argv[0].startswith("-"):
        print("usage: python -m acquire.demo OUTDIR", file=sys.stderr)
        return 2
    out = Path(argv[0])
    out.mkdir(parents=True, exist_ok=True)
    return acquire_main(["--sim", "--out", str(out / "session.h5")])


if __name__ == "__main__":
    sys.exit(main())
