"""The ``analyze`` command: a session file (or an offline recording) to results and a report.

Usage::

    analyze SESSION.h5 --out DIR [--config analysis.yaml] [--set section.key=value ...]
                                 [--from STAGE] [--debug]
    analyze VIDEO.cihx --daq DAQFILE [--channels CHANNELS.yaml] --model MODEL.yaml --out DIR
            [--trigger-sample N] [--trigger-frame N | --sync hit] [--scale S | --scale-from-length]
    analyze S1.h5 S2.h5 ... --out DIR [options]     (a campaign: analysis.pipeline.campaign)
    analyze --print-config
"""
from __future__ import annotations

import argparse
import glob
import sys
import traceback
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.pipeline.analyze import (EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_NO_RESULT, NoResult,
                                                 SessionOptions, UntrustedResult, analyze_into, check_cluster,
                                                 prepare_output, settings_from)
from fullfield.analysis.pipeline.inputs import add_roving, frame_window, load_session, parse_frames
from fullfield.analysis.pipeline.offline import add_offline_arguments, describe_sync, load_offline, options_from_args, video_files
from fullfield.analysis.pipeline.outputs import ROUTES
from fullfield.analysis.pipeline.route_status import STATUS_OK
from fullfield.analysis.pipeline.runner import STAGES, RunResult
from fullfield.analysis.pipeline.settings import AnalysisSettings, parse_settings, settings_yaml
from fullfield.analysis.pipeline.summary import route_sentence
from fullfield.drivers.errors import FullfieldError, one_line
from fullfield.drivers.storage.atomic import check_writable
from fullfield.drivers.program_exit import exit_with
from fullfield.drivers.version import package_version

__all__ = ["build_parser", "format_summary", "main"]

VIDEO_SUFFIXES = (".cih", ".cihx", ".mraw")
SESSION_SUFFIXES = (".h5", ".hdf5")


def build_parser() -> argparse.ArgumentParser:
    """The ``analyze`` command line's parser.

    Returns
    -------
    argparse.ArgumentParser
        Its options and their help (``analyze --help``).
    """
    parser = argparse.ArgumentParser(
        prog="analyze",
        description="DIC -> FRFs -> hybrid EMA -> FE model updating, from a session file or a recording.",
        epilog=f"Exit status: 0 done; {EXIT_BAD_INPUT} a usage error or bad input (arguments, settings, files, "
               f"an output folder that cannot be written); {EXIT_NO_RESULT} the analysis could not produce a "
               f"trustworthy result on these data (the message says why; when no update route could be trusted, "
               f"results.h5 and the report are written all the same and say why); {EXIT_INTERRUPTED} "
               f"interrupted (Ctrl-C).",
    )
    parser.add_argument("input", nargs="*", help="session .h5, or a Photron .cihx/.cih/.mraw (with --daq, --model); "
                                                 "several sessions (or a quoted glob): a campaign, each into DIR/NAME")
    parser.add_argument("--out", help="folder for results.h5, report.html and figures/")
    parser.add_argument("--config", help="analysis config YAML (defaults: `analyze --print-config`)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override one setting, e.g. updating.weighting=unitary (repeatable)")
    parser.add_argument("--frames", metavar="START:STOP",
                        help="analyse only these frames of the video (STOP excluded; it must hold the trigger "
                             "frame): a quick look at a long recording; the DAQ record is used whole")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="track the video on a Dask cluster, e.g. tcp://HOST:8786 (dic.scheduler; "
                             "needs pip install fullfield[dask], and the workers must see the video's path)")
    parser.add_argument("--from", dest="start_from", choices=list(STAGES),
                        help="re-run this stage and all after it, even if cached")
    parser.add_argument("--daq", help="offline: the DAQ file (a session .h5, plain HDF5, NI .tdms, UFF 58)")
    parser.add_argument("--model", help="offline: nominal model YAML (length, height, width, E, density, supports)")
    add_offline_arguments(parser, help_prefix="offline: ")
    parser.add_argument("--roving", help="a roving-hammer session (acquire --preset roving-hammer) of the same "
                                         "structure: the accelerometer route then uses its hit positions")
    parser.add_argument("--print-config", action="store_true", help="print the default analysis config and exit")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``analyze``; returns the exit status.

    0 done; `EXIT_BAD_INPUT` (2) a usage error or bad input, found before or while loading;
    `EXIT_NO_RESULT` (3) a stage found that the data give no trustworthy result (an
    `AnalysisError` from the stage chain), or no update route gave a trustworthy answer (the
    results and the report are published, and the summary table printed, before the error
    line); `EXIT_INTERRUPTED` (130) Ctrl-C.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments, without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0, `EXIT_BAD_INPUT`, `EXIT_NO_RESULT` or `EXIT_INTERRUPTED`.
    """
    args = build_parser().parse_args(_joined_values(sys.argv[1:] if argv is None else list(argv)))
    try:
        return _main(args)
    except BaseException as exc:
        if _interrupted(exc):
            print("analyze: interrupted; the results in the output folder are those of the run before, and the "
                  "stages this run finished are kept: run it again to go on from there", file=sys.stderr)
            return EXIT_INTERRUPTED
        if not isinstance(exc, FullfieldError):
            raise
        if args.debug:
            traceback.print_exc()
        print(f"analyze: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_NO_RESULT if isinstance(exc, NoResult) else EXIT_BAD_INPUT


#: Options whose value may start with "-" (a negative frame index counts from the end).
NEGATIVE_VALUE_OPTIONS = ("--frames",)


def _joined_values(argv: list[str]) -> list[str]:
    """`argv` with ``--frames -3200:`` given as ``--frames=-3200:``, which argparse would take for an option."""
    out: list[str] = []
    items = iter(argv)
    for item in items:
        if item in NEGATIVE_VALUE_OPTIONS:
            value = next(items, None)
            if value is not None and value.startswith("-") and not value.startswith("--"):
                out.append(f"{item}={value}")
                continue
            out.append(item)
            if value is not None:
                out.append(value)
            continue
        out.append(item)
    return out


def _interrupted(exc: BaseException | None) -> bool:
    """Whether Ctrl-C is behind `exc`: a library may turn the KeyboardInterrupt it caught into an
    error of its own (pyuff, writing a UFF file, raises "Error refreshing UFF file")."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _main(args: argparse.Namespace) -> int:
    if args.print_config:
        print(settings_yaml(parse_settings()), end="")
        return 0
    if not args.input or not args.out:
        raise ArgumentError("give the input and --out DIR, e.g. `analyze test.h5 --out results`")
    if len(args.input) > 1 or any(glob.has_magic(item) for item in args.input):
        return _campaign(args)
    args.input = args.input[0]
    settings = _settings(args, [f"dic.scheduler={args.scheduler}"] if args.scheduler else [])
    out = Path(args.out)
    # Before any stage: a read-only or full output folder is said now, not after minutes of work.
    prepare_output(out, _input_files(args), note=lambda line: print(f"analyze: note: {line}", file=sys.stderr))
    check_cluster(settings.dic.scheduler)
    inputs = _load(args)
    if args.frames:
        try:
            inputs = frame_window(inputs, *parse_frames(args.frames, inputs.video.n_frames))
        except Exception:
            inputs.close()
            raise
    if args.roving:
        try:
            add_roving(inputs, args.roving, allow_external=args.allow_external)
        except Exception:
            inputs.close()
            raise
    if inputs.sync is not None:
        # Said before the work starts: a wrong trigger or scale is seen before minutes are spent.
        print(f"lined up: {describe_sync(inputs.sync)}")
    if not inputs.complete:
        print(f"analyze: warning: {inputs.label} is marked incomplete (the test was interrupted); "
              "the results rest on a partial record", file=sys.stderr)
    bars = _Bars(enabled=not args.quiet)
    untrusted: UntrustedResult | None = None
    try:
        analysis = analyze_into(inputs, settings, out, start_from=args.start_from, progress=bars)
    except UntrustedResult as exc:
        # Published all the same: the table and the files say why, the error line follows.
        if exc.analysis is None:
            raise
        untrusted, analysis = exc, exc.analysis
    finally:
        bars.close()
    result, elapsed, html = analysis.result, analysis.elapsed, analysis.report
    print(format_summary(result, elapsed))
    print(f"wrote {out / 'results.h5'}" + (f" and {out / 'report.html'}" if html else ""))
    if untrusted is not None:
        raise untrusted
    return 0


def _settings(args: argparse.Namespace, extra: list[str]) -> AnalysisSettings:
    """The analysis settings of --config and --set (then `extra` overrides), checked."""
    return settings_from(args.config, list(args.set) + extra)


OFFLINE_OPTIONS = ("daq", "channels", "model", "trigger_sample", "trigger_frame", "scale", "sync")

def _input_files(args: argparse.Namespace) -> dict[str, str | Path | None]:
    """Every file the run reads, by what it is (the video with the files beside it)."""
    given = Path(args.input)
    files: dict[str, str | Path | None] = {}
    files.update(video_files(given) if given.suffix.lower() in VIDEO_SUFFIXES else {"the session file": given})
    files.update({"the DAQ file": args.daq, "the model": args.model, "the channel map": args.channels,
                  "the analysis config": args.config, "the roving session": args.roving})
    return files


def _campaign(args: argparse.Namespace) -> int:
    """Several sessions: each analysed into its own folder, then the campaign's table."""
    from fullfield.analysis.pipeline.campaign import expand_sessions, run_campaign, write_campaign

    given = [f"--{name.replace('_', '-')}" for name in OFFLINE_OPTIONS if getattr(args, name) is not None]
    if given or args.scale_from_length or args.roving:
        raise ArgumentError(f"{' '.join(given) or '--scale-from-length or --roving'}: a campaign takes session "
                            "files only; analyze each offline recording on its own (or import it with "
                            "`acquire import` first)")
    sessions = expand_sessions(args.input)
    for path in sessions:
        if path.suffix.lower() not in SESSION_SUFFIXES:
            raise ArgumentError(f"{path}: a campaign takes session files ({', '.join(SESSION_SUFFIXES)})")
    out = Path(args.out)
    check_writable(out)
    # Settings are checked once here, before any session starts; --scheduler runs sessions as tasks
    # (each session's DIC then runs on the worker that has it).
    check_cluster(_settings(args, [f"dic.scheduler={args.scheduler}"] if args.scheduler else []).dic.scheduler)
    options = SessionOptions(config=args.config, overrides=tuple(args.set), start_from=args.start_from,
                             frames=args.frames, allow_external=args.allow_external)
    where = f"on {args.scheduler}" if args.scheduler else "here, one after the other"
    print(f"campaign: {len(sessions)} sessions into {out}, {where}")

    def said(row) -> None:
        print(f"  {row.session}: " + ("done" if row.status == 0 else f"failed ({row.status}): {row.error}"))

    rows = run_campaign(sessions, out, options, args.scheduler, report=said,
                        note=lambda line: print(f"analyze: note: {line}", file=sys.stderr))
    files = write_campaign(out, rows)
    print(f"wrote {', '.join(str(out / f) for f in files)}")
    failed = sum(r.status != 0 for r in rows)
    if failed:
        print(f"analyze: warning: {failed} of {len(rows)} sessions failed (see campaign.csv)", file=sys.stderr)
    if failed < len(rows):
        return 0
    return EXIT_NO_RESULT if any(r.status == EXIT_NO_RESULT for r in rows) else EXIT_BAD_INPUT


def _load(args: argparse.Namespace):
    path = Path(args.input)
    suffix = path.suffix.lower()
    if suffix in VIDEO_SUFFIXES:
        if not args.daq or not args.model:
            raise ArgumentError(f"{path} is a video: also give --daq DAQFILE and --model MODEL.yaml "
                                "(and --channels CHANNELS.yaml for a DAQ file other than a session; docs/offline.md)")
        return load_offline(path, args.daq, args.model, options_from_args(args))
    if suffix not in SESSION_SUFFIXES:
        raise ArgumentError(f"{path}: not a Photron video ({', '.join(VIDEO_SUFFIXES)}) nor a session file "
                            f"({', '.join(SESSION_SUFFIXES)}); other video formats are not read")
    given = [f"--{name.replace('_', '-')}" for name in OFFLINE_OPTIONS if getattr(args, name) is not None]
    if given or args.scale_from_length:
        raise ArgumentError(f"{' '.join(given) or '--scale-from-length'}: for a video input; a session file holds its "
                            "DAQ, model, trigger and scale")
    return load_session(path, allow_external=args.allow_external)


def _regions(positions: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """The contiguous runs of `mask` as (first, last) positions."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [(float(positions[a]), float(positions[b - 1])) for a, b in zip(edges[0::2], edges[1::2])]


def format_summary(result: RunResult, elapsed: float) -> str:
    """The summary table printed at the end of a run.

    Parameters
    ----------
    result : RunResult
        The run: its summary, the stages it ran with their times, and the update's MACs.
    elapsed : float
        Wall time of the whole run, s.

    Returns
    -------
    str
        The table's lines: the stages run, the identified modes, and per route the
        updated E, the anomaly and the MACs.
    """
    s = result.summary
    ran = ", ".join(f"{name} {result.seconds[name]:.1f} s" for name in result.recomputed)
    lines = [f"stages run: {ran or 'none (all cached)'}; {elapsed:.1f} s in all"]
    freqs, damping = np.atleast_1d(s.get("frequencies_hz", [])), np.atleast_1d(s.get("damping_ratio", []))
    damping_std = np.atleast_1d(s.get("damping_std", np.full(damping.shape, np.nan)))
    errors = np.atleast_1d(s.get("frequency_errors", [np.nan] * len(freqs)))
    lines.append("mode  frequency [Hz]       damping [%]  error vs truth [%]")
    for i, (f, z) in enumerate(zip(freqs, damping)):
        err = errors[i] if i < len(errors) else np.nan
        sd = damping_std[i] if i < len(damping_std) else np.nan
        zeta = f"{100 * z:.3f}" + ("" if np.isnan(sd) else f" +- {100 * sd:.2g}")
        lines.append(f"{i + 1:>4}  {f:>14.2f}  {zeta:>16}  {'' if np.isnan(err) else f'{100 * err:+.3f}':>18}")
    routes = result.outputs.update.routes if result.outputs.update is not None else {}
    for route in ROUTES:
        if f"{route}_E_global" not in s:
            continue
        r = routes.get(route)
        mac0 = np.atleast_1d(r.mac_initial if r is not None else [])
        mac1 = np.atleast_1d(r.mac_final if r is not None else [])
        status = str(s.get(f"{route}_status", STATUS_OK))
        if status != STATUS_OK:
            # A route that failed says so, and gives no figures.
            lines.append(f"{route:>13}: NOT TRUSTED, no figures given: {status}")
            lines.append(f"{'':>15}{s[f'{route}_iterations']} iterations ({s[f'{route}_stop_reason']})")
            if f"{route}_model_frequency_errors" in s:
                errors_model = 100 * np.atleast_1d(s[f"{route}_model_frequency_errors"])
                lines.append(f"{'':>15}updated model vs measured frequencies [%]: "
                             f"{np.array2string(errors_model, precision=3, sign='+')}")
            continue
        lines.append(f"{route:>13}: {route_sentence(s, route) or 'status ' + status}")
        lines.append(f"{'':>15}{s[f'{route}_iterations']} iterations ({s[f'{route}_stop_reason']}); largest "
                     f"smoothed height reduction {1000 * s[f'{route}_anomaly_depth_m']:.2f} mm (not the notch's "
                     "depth: the modes determine its compliance, not its depth and width apart)")
        if (width := s.get("anomaly_width_m")) and f"{route}_depth_at_width_m" in s:
            lines.append(f"{'':>15}a notch {1000 * width:.1f} mm wide that adds that compliance is "
                         f"{1000 * s[f'{route}_depth_at_width_m']:.2f} mm deep")
        if r is not None and r.support is not None:
            regions = _regions(np.asarray(r.element_centres), np.asarray(r.support, bool))
            where = ", ".join(f"{1000 * a:.0f}-{1000 * b:.0f} mm" for a, b in regions) or "none"
            lines.append(f"{'':>15}localised in {int(r.localisation_iterations or 0)} iterations "
                         f"({r.localisation_stop_reason or ''}); anomalies quantified at {where}")
        if f"{route}_element_dip_depth_m" in s:
            second = s[f"{route}_second_dip_depth_m"]
            flag = "  AMBIGUOUS: two dips of nearly the same depth" if s.get(f"{route}_ambiguous") else ""
            lines.append(
                f"{'':>15}deepest element {1000 * s[f'{route}_element_dip_depth_m']:.2f} mm at "
                f"{1000 * s[f'{route}_element_dip_position_m']:.1f} mm; next dip "
                + ("none" if np.isnan(second) else
                   f"{1000 * second:.2f} mm at {1000 * s[f'{route}_second_dip_position_m']:.1f} mm") + flag)
        if f"{route}_model_frequency_errors" in s:
            errors_model = 100 * np.atleast_1d(s[f"{route}_model_frequency_errors"])
            lines.append(f"{'':>15}updated model vs measured frequencies [%]: "
                         f"{np.array2string(errors_model, precision=3, sign='+')}")
        if mac0.size:
            lines.append(f"{'':>15}MAC before {np.array2string(mac0, precision=4)}, after {np.array2string(mac1, precision=4)}")
        if f"{route}_position_error" in s:
            lines.append(
                f"{'':>15}vs truth: location {100 * s[f'{route}_position_error']:.2f} % of length, depth "
                f"{100 * s[f'{route}_depth_error']:.1f} %, E {100 * s.get(f'{route}_E_error', np.nan):.2f} %"
            )
    return "\n".join(lines)


class _Bars:
    """tqdm bars per stage, fed by the pipeline's progress callback."""

    #: Stage -> (unit of its counts, whether tqdm abbreviates them as k, M).
    UNITS = {"dic": (" subset-frames", True), "update": (" iterations", False)}

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.bars: dict[str, Any] = {}  # stage -> its tqdm bar

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        bar = self.bars.get(stage)
        if bar is None:
            unit, scale = self.UNITS.get(stage, ("step", False))
            bar = self.bars[stage] = tqdm(total=total, desc=stage, unit=unit, unit_scale=scale, leave=False,
                                          file=sys.stderr)
        bar.total = total
        bar.n = done
        bar.refresh()

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        self.bars.clear()


def entry() -> NoReturn:
    """The ``analyze`` console script: `main` with the command line, then exit with its status."""
    exit_with(main())


if __name__ == "__main__":
    entry()
