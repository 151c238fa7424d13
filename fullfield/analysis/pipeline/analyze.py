"""One analysis into one output folder, as a function: what ``analyze`` and campaigns both call.

The command line (`analysis.pipeline.cli`) parses its arguments, loads the records and calls
`prepare_output` and `analyze_into`; a campaign (`analysis.pipeline.campaign`) calls
`analyze_session` for each of its sessions. Errors come as exceptions of the package's family
(`drivers.errors.FullfieldError`): `NoResult` when a stage found that the data give no
trustworthy answer, any other for bad input; nothing here prints or exits. When every update
route ran but none gave a trustworthy answer (`analysis.pipeline.route_status`), the results
and the report are published all the same (they say why) and `UntrustedResult`, a `NoResult`
that carries the published `Analysis`, is raised after.

What a run writes in its folder: ``results.h5``, ``report.html``, ``figures/``, the UFF files
and the file set's manifest, published together (`drivers.storage.fileset.FileSet`), and the
stage cache ``.cache/`` while it runs.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.pipeline.inputs import Inputs, frame_window, load_session, parse_frames
from fullfield.analysis.pipeline.offline import describe_sync
from fullfield.analysis.pipeline.outputs import ROUTES, needed
from fullfield.analysis.pipeline.results_file import write_results
from fullfield.analysis.pipeline.route_status import no_result_message
from fullfield.analysis.pipeline.runner import STAGES, RunResult, run
from fullfield.analysis.pipeline.settings import AnalysisSettings, parse_settings, settings_yaml
from fullfield.analysis.pipeline.stage_cache import CACHE_FOLDER, StageCache
from fullfield.drivers.config import read_text_file
from fullfield.drivers.storage.atomic import check_writable, same_file
from fullfield.drivers.storage.fileset import MANIFEST, FileSet, published_files, tidy

__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "EXIT_NO_RESULT", "RUN_FILES", "RUN_FOLDERS", "Analysis",
           "NoResult", "SessionOptions", "UntrustedResult", "analyze_into", "analyze_session", "check_cluster", "check_inputs_apart",
           "export_uff", "prepare_output", "settings_from"]

#: Exit status of a usage error or bad input (arguments, settings, files, the output folder).
EXIT_BAD_INPUT = 2
#: Exit status of an analysis that could not produce a trustworthy result on its data.
EXIT_NO_RESULT = 3
#: Exit status of a run stopped by Ctrl-C (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130

#: What a run writes in its output folder: these names at its top, and everything below these folders.
RUN_FILES = ("results.h5", "report.html", MANIFEST)
RUN_FOLDERS = (CACHE_FOLDER, "figures")

Progress = Callable[[str, int, int], None]


class NoResult(AnalysisError):
    """A stage found that these data give no trustworthy answer (the input itself was usable)."""


class UntrustedResult(NoResult):
    """Every update route ran, none gave a trustworthy answer; the results were published (they say why).

    Parameters
    ----------
    message : str
        Why, in one line: each route's status (`analysis.pipeline.route_status.no_result_message`).
    analysis : Analysis or None
        The published run, for the caller to show (``analyze`` prints its summary table); None
        once the error has been pickled (it stays behind).
    """

    def __init__(self, message: str, analysis: "Analysis | None" = None) -> None:
        super().__init__(message)
        self.analysis = analysis


@dataclass(frozen=True)
class Analysis:
    """One analysis that ran to its end and was published.

    Attributes
    ----------
    result : RunResult
        The stages' outputs, cache keys, summary and times.
    elapsed : float
        Wall time of the stages and the writing, s.
    report : bool
        Whether ``report.html`` was written (``report.enabled``).
    out : Path
        The output folder.
    """

    result: RunResult
    elapsed: float
    report: bool
    out: Path


@dataclass(frozen=True)
class SessionOptions:
    """What a campaign gives every session's analysis (the ``analyze`` options it passes on).

    Attributes
    ----------
    config : str or None
        The analysis config YAML's path (``--config``); None: the defaults.
    overrides : tuple of str
        ``section.key=value`` settings (``--set``), applied after the config.
    start_from : str or None
        Re-run this stage and all after it (``--from``).
    frames : str or None
        ``START:STOP`` frames of each video to analyse (``--frames``).
    allow_external : bool
        Read HDF5 links and external storage that leave the session's folder (``--allow-external``).
    """

    config: str | None = None
    overrides: tuple[str, ...] = field(default_factory=tuple)
    start_from: str | None = None
    frames: str | None = None
    allow_external: bool = False


def settings_from(config: str | Path | None, overrides: list[str] | tuple[str, ...]) -> AnalysisSettings:
    """The analysis settings of a config file (or the defaults) and overrides, checked.

    Parameters
    ----------
    config : str or Path or None
        The analysis config YAML; None: the defaults.
    overrides : sequence of str
        ``section.key=value`` items, applied in order after the config.

    Returns
    -------
    AnalysisSettings
        Every stage's settings.

    Raises
    ------
    ConfigError
        On an unreadable config, an unknown key or a bad value (the message names it).
    """
    config_text, config_name = "", "<defaults>"
    if config:
        config_text = read_text_file(config, "the analysis config")
        config_name = str(config)
    return parse_settings(config_text, config_name, list(overrides))


def check_cluster(scheduler: str | None) -> None:
    """Connect to the Dask scheduler once before any work, and let go again.

    A wrong address, a peer that is not a scheduler or a cluster without workers is bad input,
    said now, not in the DIC stage.

    Parameters
    ----------
    scheduler : str or None
        The scheduler's address (``dic.scheduler``); None: nothing to check.

    Raises
    ------
    ArgumentError
        When the cluster cannot be used (the message starts with ``--scheduler:``).
    """
    if scheduler is None:
        return
    from fullfield.analysis.dic.distributed import connect  # dask loads only for a cluster

    try:
        client, own = connect(scheduler)
    except AnalysisError as exc:
        raise ArgumentError(f"--scheduler: {exc}") from None
    if own:
        client.close()


def check_inputs_apart(out: Path, inputs: Mapping[str, str | Path | None]) -> None:
    """Refuse a run whose output folder would write over (or remove) one of its own inputs.

    A run writes `RUN_FILES`, the UFF files and everything under `RUN_FOLDERS` in `out`, and
    removes the files the previous set published that the new one lacks.

    Parameters
    ----------
    out : Path
        The output folder.
    inputs : mapping
        What the input is (``"the session file"``) -> its path, None where not given.

    Raises
    ------
    ArgumentError
        Naming the input at risk and the folder.
    """
    folder = out.resolve()
    previous = set(published_files(out))
    for what, path in inputs.items():
        if path is None:
            continue
        resolved = Path(path).resolve()
        try:
            relative: Path | None = resolved.relative_to(folder)
        except ValueError:
            relative = None
        at_risk = relative is not None and (
            relative.parts[0] in RUN_FOLDERS or relative.as_posix() in previous
            or (len(relative.parts) == 1 and (relative.name in RUN_FILES or relative.suffix.lower() == ".uff")))
        # a hard link or symbolic link to the input under a name the run writes is the input too
        at_risk = at_risk or any(same_file(path, out / name) for name in (*RUN_FILES, *previous)
                                 if (out / name).exists())
        if at_risk:
            raise ArgumentError(f"--out {out}: the run would write over {what} {path} (results.h5, report.html, "
                                f"*.uff, figures/ and .cache/ are the run's); move it out of the folder or choose "
                                "another --out")


def prepare_output(out: Path, inputs: Mapping[str, str | Path | None],
                   note: Callable[[str], None] | None = None) -> None:
    """Check the output folder before the records are read, and tidy what a killed run left.

    Parameters
    ----------
    out : Path
        The output folder (made when missing).
    inputs : mapping
        Every file the run reads, by what it is (`check_inputs_apart`).
    note : callable(str), optional
        Called with each line of what was tidied (a publication a killed run left half done,
        finished; its temporary files, removed).

    Raises
    ------
    StorageError
        When the folder cannot be written (read-only, full) or holds a publication that cannot
        be finished.
    ArgumentError
        When the run would write over one of its inputs.
    """
    check_writable(out)
    check_inputs_apart(out, inputs)
    for line in tidy(out, ("figures",)):
        if note is not None:
            note(line)


def export_uff(outputs: FileSet, result: RunResult) -> None:
    """FRFs and mode shapes of camera and accelerometers as UFF files of the run's set.

    Parameters
    ----------
    outputs : FileSet
        The run's files: ``camera_frf.uff``, ``accelerometer_frf.uff``,
        ``camera_shapes.uff`` and ``accelerometer_shapes.uff`` join it, each with its units
        (164) and nodes (2411), one node numbering for the run
        (`analysis.pipeline.uff_export.write_run_uff`).
    result : RunResult
        The run whose DIC, FRF and EMA outputs are exported.
    """
    from fullfield.analysis.pipeline.uff_export import write_run_uff

    done = result.outputs
    write_run_uff(outputs, needed(done.frf, "frf"), needed(done.ema, "ema"), needed(done.dic, "dic"))


def analyze_into(inputs: Inputs, settings: AnalysisSettings, out: Path, *, start_from: str | None = None,
                 progress: Progress | None = None) -> Analysis:
    """Run every stage on `inputs` and publish the results in `out` (call `prepare_output` first).

    Each stage is kept in ``out/.cache`` the moment it ends, so a later failure or a kill costs
    no finished stage; the results, UFF files, report and figures are written whole, then
    published together, so a failure before the end leaves the previous run's set as it was.

    Parameters
    ----------
    inputs : Inputs
        The records (closed when this returns or raises).
    settings : AnalysisSettings
        Every stage's settings.
    out : Path
        The output folder.
    start_from : str, optional
        Re-run this stage and all after it even if cached.
    progress : callable, optional
        ``progress(stage, done, total)`` (`analysis.pipeline.run`).

    Returns
    -------
    Analysis
        The run's result, its wall time, and whether a report was written.

    Raises
    ------
    UntrustedResult
        When no update route gave a trustworthy answer (`analysis.pipeline.route_status`):
        raised after the results, the UFF files and the report were published, which say why.
    NoResult
        When a stage found that the data give no trustworthy result (nothing published).
    FullfieldError
        On bad input found while running (an unreadable frame) or a folder that cannot be
        written.
    """
    cache = StageCache(out)
    # Record-long intermediates (the DIC's deflection records) go to the cache folder as they
    # are made, not into memory; `cache.clear` removes them with the rest.
    inputs.scratch = cache.scratch
    with inputs, FileSet(out) as outputs:
        started = time.perf_counter()
        try:
            result = run(inputs, settings, start_from=start_from, progress=progress, lookup=cache.lookup,
                         on_stage=cache.store)
        except NoResult:
            raise
        except AnalysisError as exc:
            raise NoResult(str(exc)) from exc
        elapsed = time.perf_counter() - started
        metadata: dict[str, object] = {"input": inputs.label, "input_complete": inputs.complete,
                                       "settings": settings_yaml(settings), "run_id": result.run_id}
        if inputs.sync is not None:
            metadata["synchronisation"] = describe_sync(inputs.sync)
        with outputs.file("results.h5") as tmp:
            trees = result.outputs.trees()
            write_results(tmp, {n: (result.keys[n], trees[n]) for n in STAGES}, result.summary, metadata)
        if settings.report.uff:
            export_uff(outputs, result)
        if settings.report.enabled:
            from fullfield.analysis.pipeline.report import build_report  # matplotlib loads only for a report

            figures, html = build_report(inputs, settings, result)
            for name, png in figures.items():
                outputs.write_bytes(f"figures/{name}.png", png)
            outputs.write_text("report.html", html)
        outputs.publish()
    cache.clear()
    analysis = Analysis(result, elapsed, bool(settings.report.enabled), out)
    untrusted = no_result_message(result.summary, ROUTES)
    if untrusted is not None:
        raise UntrustedResult(untrusted, analysis)
    return analysis


def analyze_session(session: str | Path, out: str | Path, options: SessionOptions = SessionOptions()) -> Analysis:
    """Analyse one session file into `out`, as ``analyze SESSION --out OUT`` with `options` does.

    Parameters
    ----------
    session : str or Path
        The session file.
    out : str or Path
        Its output folder.
    options : SessionOptions
        Config, overrides, ``--from``, ``--frames``, ``--allow-external``.

    Returns
    -------
    Analysis
        The published run.

    Raises
    ------
    NoResult
        When a stage found that the data give no trustworthy result (an `UntrustedResult`
        when the results were published all the same).
    FullfieldError
        On bad input: settings, the session, the frames, the output folder.
    """
    session, out = Path(session), Path(out)
    settings = settings_from(options.config, options.overrides)
    prepare_output(out, {"the session file": session, "the analysis config": options.config})
    inputs = load_session(session, allow_external=options.allow_external)
    if options.frames:
        try:
            inputs = frame_window(inputs, *parse_frames(options.frames, inputs.video.n_frames))
        except Exception:
            inputs.close()
            raise
    return analyze_into(inputs, settings, out, start_from=options.start_from)
