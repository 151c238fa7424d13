"""The ``acquire`` command: record one impact test into a session file.

Usage::

    acquire --sim --out test.h5                     # the virtual lab, embedded default
    acquire --sim --preset offcentre-notch --out test.h5
    acquire --sim --config tweaks.yaml --out test.h5  # tweaks merged over the default
    acquire --config lab.yaml --out test.h5         # a complete lab config
    acquire config [--preset NAME]                  # print the default config (or a preset's)

Errors print the one-line message of the `FullfieldError` and exit with
status 2; ``--debug`` shows the traceback instead.
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time

from drivers.errors import FullfieldError

EXIT_ERROR = 2


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="acquire",
        description="Record one impact test (camera + DAQ, started by a trigger) into a session file.",
        epilog="'acquire config [--preset NAME]' prints the default lab config.",
    )
    p.add_argument("--sim", action="store_true", help="run on the virtual lab (the embedded default config)")
    p.add_argument("--config", metavar="FILE", help="lab config (YAML); merged over the default with --sim")
    p.add_argument("--preset", metavar="NAME", help="a preset over the default: offcentre-notch, double-hit")
    p.add_argument("--out", metavar="FILE.h5", help="the session file to write")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _config_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="acquire config", description="Print the default lab config.")
    p.add_argument("--preset", metavar="NAME", default="default",
                   help="print the default merged with this preset instead")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acquire`` console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        if argv and argv[0] == "config":
            return _print_config(_config_parser().parse_args(argv[1:]))
        return _acquire(_parser().parse_args(argv), argv)
    except FullfieldError as exc:
        if debug:
            raise
        print(f"acquire: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("acquire: interrupted; no session file was written", file=sys.stderr)
        return 130


def _print_config(args: argparse.Namespace) -> int:
    from acquire import config as lab_config

    if args.preset == "default":
        sys.stdout.write(lab_config.default_text())
    else:
        sys.stdout.write(lab_config.load(preset=args.preset).text)
    return 0


def _acquire(args: argparse.Namespace, argv: list[str]) -> int:
    from drivers.errors import ConfigError

    if not args.out:
        raise ConfigError("no output file: give --out FILE.h5")
    from acquire import config as lab_config
    from acquire.run import run_test

    config = lab_config.load(args.config, sim=args.sim, preset=args.preset)
    progress = None if args.quiet else _tqdm_progress
    start = time.perf_counter()
    summary = run_test(config, args.out, progress=progress,
                       command=shlex.join(["acquire", *argv]))
    for line in summary.lines():
        print(line)
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


def _tqdm_progress(iterable, total: int, desc: str):
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit="frame", leave=False, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
