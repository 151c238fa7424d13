"""The ``acquire`` command: record one impact test into a session file.

Usage::

    acquire --sim --out test.h5                     # the virtual lab, embedded default
    acquire --sim --preset offcentre-notch --out test.h5
    acquire --sim --config tweaks.yaml --out test.h5  # tweaks merged over the default
    acquire --config lab.yaml --out test.h5         # a complete lab config
    acquire --sim --preset roving-hammer --out r.h5  # a roving hammer: one DAQ block per hit
    acquire config [--preset NAME]                  # print the default config (or a preset's)
    acquire check --config lab.yaml                 # open each device, say what it found, close it
    acquire check --sim
    acquire import VIDEO.cih --daq DAQFILE [--channels CHANNELS.yaml] --model MODEL.yaml
                   [--trigger-sample N] [--trigger-frame N | --sync hit] [--scale S | --scale-from-length]
                   [--copy] --out session.h5      # a recording made elsewhere, as a session

With ``session.roving`` in the config the test is a roving-hammer test
(`acquire.roving`). Errors print the one-line message of the
`FullfieldError` and exit with status 2; ``--debug`` shows the traceback
instead. Ctrl-C or a device failure during a test saves what was recorded,
marked incomplete (`acquire.partial`), and exits with 130 (Ctrl-C) or 2, the
message saying where the partial data went. User documentation:
``docs/acquire.md``.
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import NoReturn

from fullfield.acquire.partial import AcquisitionAborted
from fullfield.drivers.errors import FullfieldError, one_line
from fullfield.drivers.program_exit import exit_with
from fullfield.drivers.version import package_version

__all__ = ["EXIT_ERROR", "main"]

EXIT_ERROR = 2
#: The names of session files (what ``analyze`` reads as one).
SESSION_SUFFIXES = (".h5", ".hdf5")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="acquire",
        description="Record one impact test (camera + DAQ, started by a trigger) into a session file.",
        epilog="'acquire config [--preset NAME]' prints the default lab config; "
               "'acquire check --config FILE' (or --sim) opens each device and says what it found. "
               "Exit status: 0 done; 2 a usage error, bad input or a device failure (a stopped test's "
               "records saved, marked incomplete); 130 interrupted (Ctrl-C).",
    )
    p.add_argument("--sim", action="store_true", help="run on the virtual lab (the embedded default config)")
    p.add_argument("--config", metavar="FILE", help="lab config (YAML); merged over the default with --sim")
    p.add_argument("--preset", metavar="NAME",
                   help="a preset over the default: offcentre-notch, double-hit, roving-hammer")
    p.add_argument("--out", metavar="FILE.h5", help="the session file to write (a new file, unless --overwrite)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing session file at --out (an old output; never one of the inputs)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    return p


def _config_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="acquire config", description="Print the default lab config.")
    p.add_argument("--preset", metavar="NAME", default="default",
                   help="print the default merged with this preset instead")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _check_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="acquire check",
                                description="Open each configured device, report what it found, close it.")
    p.add_argument("--sim", action="store_true", help="check the virtual lab (the embedded default config)")
    p.add_argument("--config", metavar="FILE", help="lab config (YAML); merged over the default with --sim")
    p.add_argument("--preset", metavar="NAME", help="a preset over the default")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _import_parser() -> argparse.ArgumentParser:
    from fullfield.analysis.pipeline.offline import add_offline_arguments

    p = argparse.ArgumentParser(prog="acquire import",
                                description="Make a session file of a recording made elsewhere (video, DAQ file, "
                                            "model), lined up as analyze reads it offline; docs/offline.md.")
    p.add_argument("video", help="the Photron .cih/.cihx/.mraw")
    p.add_argument("--daq", required=True, help="the DAQ file (a session .h5, plain HDF5, NI .tdms, UFF 58)")
    p.add_argument("--model", required=True, help="nominal model YAML (length, height, width, E, density, supports)")
    add_offline_arguments(p)
    p.add_argument("--copy", action="store_true", help="copy the frames into the session instead of linking the video")
    p.add_argument("--out", required=True, metavar="FILE.h5",
                   help="the session file to write (a new file, unless --overwrite)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing file at --out (an old output; never one of the inputs)")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acquire`` console script; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments without the program name (``["--sim",
        "--out", "test.h5"]``, ``["config", ...]``, ``["check", ...]``);
        None: ``sys.argv[1:]``.

    Returns
    -------
    int
        0 on success, `EXIT_ERROR` (2) on an error, 130 on Ctrl-C (or the
        exit code of an aborted acquisition).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        if argv and argv[0] == "config":
            return _print_config(_config_parser().parse_args(argv[1:]))
        if argv and argv[0] == "check":
            return _check(_check_parser().parse_args(argv[1:]))
        if argv and argv[0] == "import":
            return _import(_import_parser().parse_args(argv[1:]), argv)
        return _acquire(_parser().parse_args(argv), argv)
    except AcquisitionAborted as exc:
        if debug:
            raise
        print(f"acquire: {'interrupted' if exc.interrupted else 'error'}: {one_line(exc)}", file=sys.stderr)
        return exc.exit_code
    except FullfieldError as exc:
        if debug:
            raise
        print(f"acquire: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("acquire: interrupted; no session file was written", file=sys.stderr)
        return 130


def _print_config(args: argparse.Namespace) -> int:
    from fullfield.acquire import config as lab_config

    if args.preset == "default":
        sys.stdout.write(lab_config.default_text())
    else:
        sys.stdout.write(lab_config.load(preset=args.preset).text)
    return 0


def _acquire(args: argparse.Namespace, argv: list[str]) -> int:
    from fullfield.drivers.errors import ConfigError

    if not args.out:
        raise ConfigError("no output file: give --out FILE.h5")
    from fullfield.acquire import config as lab_config
    from fullfield.acquire.run import run_test

    _check_out(args.out, {"the lab config": args.config}, args.overwrite)
    config = lab_config.load(args.config, sim=args.sim, preset=args.preset)
    from fullfield.drivers.storage.atomic import remove_stale_parts

    for part in remove_stale_parts(Path(args.out).parent):
        print(f"acquire: note: removed {part}, left by a run killed while writing it", file=sys.stderr)
    start = time.perf_counter()
    command = shlex.join(["acquire", *argv])
    if config.session.roving is not None:
        from fullfield.acquire.roving import run_roving

        summary = run_roving(config, args.out, announce=None if args.quiet else _announce, command=command)
    else:
        summary = run_test(config, args.out, progress=None if args.quiet else _tqdm_progress, command=command)
    for line in summary.lines():
        print(line)
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


def _check_out(out: str, inputs: dict[str, str | Path | None], overwrite: bool) -> None:
    """Refuse, before anything is read or armed, a session file that is not new or is an input."""
    from fullfield.drivers.storage.atomic import check_new_file
    from fullfield.drivers.errors import ArgumentError

    check_new_file(out, inputs, overwrite=overwrite)
    if Path(out).suffix.lower() not in SESSION_SUFFIXES:
        raise ArgumentError(f"--out {out}: a session file is named *.h5 (or *.hdf5), the names analyze reads as "
                            "sessions")


def _import(args: argparse.Namespace, argv: list[str]) -> int:
    from fullfield.acquire.importing import import_recording
    from fullfield.analysis.pipeline.offline import describe_sync, options_from_args, video_files

    _check_out(args.out, {**video_files(args.video), "the DAQ file": args.daq, "the model": args.model,
                          "the channel map": args.channels}, args.overwrite)
    sync = import_recording(args.video, args.daq, args.model, args.out, options_from_args(args),
                            video_mode="copy" if args.copy else "link", command=shlex.join(["acquire", *argv]))
    print(f"wrote {args.out}; lined up: {describe_sync(sync)}")
    session_folder = Path(args.out).resolve().parent
    if not args.copy and session_folder not in Path(args.video).resolve().parents:
        # Reading such a link is refused by default (a session file must not open any path it names).
        print(f"acquire: note: the session links the video {args.video}, outside {session_folder}: analyze it "
              "with --allow-external, or move both into one folder, or import with --copy", file=sys.stderr)
    return 0


def _check(args: argparse.Namespace) -> int:
    from fullfield.acquire import config as lab_config
    from fullfield.acquire.check import check_devices

    config = lab_config.load(args.config, sim=args.sim, preset=args.preset)
    failed = 0
    for report in check_devices(config):
        if report.ok:
            print(report.line(), flush=True)
        else:
            failed += 1
            print(f"acquire: error: {report.role} ({report.backend}): {report.text}", file=sys.stderr, flush=True)
    return EXIT_ERROR if failed else 0


def _announce(index: int, n_hits: int, position: float) -> None:
    print(f"hit {index + 1}/{n_hits}: hit the structure at x = {position:g} m", file=sys.stderr, flush=True)


def _tqdm_progress(iterable, total: int, desc: str):
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit="frame", leave=False, file=sys.stderr)


def entry() -> NoReturn:
    """The ``acquire`` console script: `main` with the command line, then exit with its status."""
    exit_with(main())


if __name__ == "__main__":
    entry()
