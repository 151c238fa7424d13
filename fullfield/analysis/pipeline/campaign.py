"""A test campaign: many sessions, each analysed on its own, and one table across them.

``analyze S1.h5 S2.h5 ... --out DIR`` (or a quoted glob) analyses each session into
``DIR/<session name>/`` exactly as ``analyze S.h5 --out DIR/<name>`` would, one after the
other here, or each as its own task on a Dask cluster (``--scheduler``: the workers run the
whole analysis of a session, and must see the session files and ``DIR`` at the same paths).
A session that fails is a row with its error; the others go on. Then ``DIR`` gets
``campaign.csv`` and ``campaign.html`` (one row per session: frequencies, the updated E,
the largest anomaly's position and depth, and the errors against the truth where the session
knows it) and ``campaign_profile.png`` (each session's identified height profile along the beam).

Session folders are named so that they never clash with the campaign's own files (a folder
named ``campaign.csv`` would stop the table from ever being published) nor hide: a session's
folder is its file's stem, except that

- leading dots become underscores (``.cache.h5`` -> ``_cache``; a hidden folder is easily
  missed, and ``..h5`` would otherwise be ``DIR`` itself);
- a stem equal to one of the campaign's files (`PUBLISHED`, and the manifest
  ``.fileset.json``) gets ``-session`` added (``campaign.csv.h5`` -> ``campaign.csv-session``);
- an empty or blank stem becomes ``session``;
- a name already taken gets ``-2``, ``-3`` ... (the first free one).

Names are compared as a case-insensitive file system does (``Campaign.CSV`` is
``campaign.csv``; Unicode normalised; trailing dots and spaces, which Windows drops, ignored),
so a campaign folder means the same on every system. Before any session runs, the folder's
unfinished publications are finished (`drivers.storage.fileset.tidy`) and a folder standing where a
campaign file goes (a session folder an older version named ``campaign.csv``) is said in one
line: minutes of work are not spent on a table that cannot be published.

In ``campaign.csv``, a text cell a spreadsheet would take for a formula (starting with ``=``,
``+``, ``-``, ``@``, a tab or a carriage return: a session named ``=1+1.h5``) is written
with a ``'`` before it, as OWASP advises; numbers (``-0.5``) are written as they are.
"""
from __future__ import annotations

import base64
import csv
import glob
import html
import io
import math
import re
import unicodedata
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from fullfield.analysis.dic.distributed import connect, gather_watched
from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.pipeline.analyze import (EXIT_BAD_INPUT, EXIT_NO_RESULT, NoResult, SessionOptions,
                                                 UntrustedResult, analyze_session)
from fullfield.analysis.pipeline.results_file import read_summary
from fullfield.analysis.pipeline.route_status import STATUS_OK
from fullfield.drivers.errors import FormatError, FullfieldError, one_line
from fullfield.drivers.storage.fileset import MANIFEST, FileSet, check_places, tidy

__all__ = ["PUBLISHED", "CampaignRow", "analyze_one", "campaign_table", "expand_sessions", "run_campaign",
           "write_campaign"]

#: The campaign's own files in its folder (published as one set, with the manifest).
PUBLISHED = ("campaign.csv", "campaign.html", "campaign_profile.png")

#: Route figures of each row, in the table's order (name in the summary after ``<route>_``, column title).
ROUTE_COLUMNS = (("E_global", "E (GPa)"), ("anomaly_position_m", "anomaly at (m)"),
                 ("anomaly_depth_m", "depth (mm)"), ("position_error", "position error (% of L)"),
                 ("depth_error", "depth error (%)"), ("E_error", "E error (%)"))
ROUTES = ("camera", "accelerometer")


@dataclass
class CampaignRow:
    """One session of a campaign.

    Attributes
    ----------
    session : str
        The session file, as given.
    folder : str
        Its results' folder.
    status : int
        ``analyze``'s exit status for it (0: done).
    error : str
        Why it failed (empty when it did not).
    summary : dict
        Its ``results.h5`` /summary (empty when it failed before publishing; a run whose routes
        all failed published one, which says why).
    profiles : dict of str to (positions, heights)
        Each trusted route's updated height profile, m along the beam and m.
    """

    session: str
    folder: str
    status: int
    error: str = ""
    summary: dict[str, Any] = field(default_factory=dict)
    profiles: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


def expand_sessions(inputs: Sequence[str]) -> list[Path]:
    """The session files named by `inputs` (paths or glob patterns), in order, each once.

    Parameters
    ----------
    inputs : sequence of str
        Session paths, or patterns such as ``"tests/*.h5"`` (for a shell that left them as they are).

    Returns
    -------
    list of Path
        The session files: each path as given, each pattern's matches sorted; a file
        named twice is kept at its first place.

    Raises
    ------
    ArgumentError
        For a pattern that matches nothing, or a path that is not an existing file.
    """
    found: list[Path] = []
    seen: set[Path] = set()
    for item in inputs:
        matches = sorted(glob.glob(item)) if glob.has_magic(item) else [item]
        if not matches:
            raise ArgumentError(f"{item}: no session file matches this pattern")
        for match in matches:
            path = Path(match)
            if not path.is_file():
                raise ArgumentError(f"{path}: no such session file")
            if path.resolve() not in seen:
                seen.add(path.resolve())
                found.append(path)
    return found


def _name_key(name: str) -> str:
    """`name` as a case-insensitive file system compares it (macOS, Windows)."""
    return unicodedata.normalize("NFC", name).casefold().rstrip(". ")


#: The comparison keys of the names a session folder must not take.
_RESERVED = frozenset(_name_key(name) for name in (*PUBLISHED, MANIFEST))


def _folder_name(stem: str) -> str:
    """The folder name for a session of this stem (the module's rule, before numbering)."""
    dots = len(stem) - len(stem.lstrip("."))
    name = "_" * dots + stem[dots:]
    if not name.strip():
        return "session"
    return f"{name}-session" if _name_key(name) in _RESERVED else name


def _folders(sessions: Sequence[Path], out: Path) -> list[Path]:
    """One results folder per session under `out`, named after it (``name``, ``name-2`` ... on a clash).

    Parameters
    ----------
    sessions : sequence of Path
        The session files.
    out : Path
        The campaign's folder.

    Returns
    -------
    list of Path
        A distinct folder per session, in order, never one of the campaign's own files nor
        hidden (the module's rule).
    """
    taken = set(_RESERVED)
    folders = []
    for path in sessions:
        base = _folder_name(path.stem)
        name, number = base, 1
        while _name_key(name) in taken:
            number += 1
            name = f"{base}-{number}"
        taken.add(_name_key(name))
        folders.append(out / name)
    return folders


def analyze_one(session: Path, folder: Path, options: SessionOptions) -> tuple[int, str, bool]:
    """One session's analysis (a campaign's task), as ``analyze SESSION --out FOLDER`` would run it.

    Parameters
    ----------
    session : Path
        The session file.
    folder : Path
        Its output folder.
    options : SessionOptions
        What every session of the campaign is given.

    Returns
    -------
    status : int
        0 done; `EXIT_NO_RESULT` when a stage found no trustworthy result; `EXIT_BAD_INPUT`
        on bad input (the session, the settings, the folder), as ``analyze`` exits.
    error : str
        The error in one line; empty when done.
    published : bool
        Whether this run published its results in `folder`: when done, and when no update route
        gave a trustworthy answer (`EXIT_NO_RESULT`, the results saying why).
    """
    try:
        analyze_session(session, folder, options)
    except UntrustedResult as exc:
        return EXIT_NO_RESULT, one_line(exc), True
    except NoResult as exc:
        return EXIT_NO_RESULT, one_line(exc), False
    except FullfieldError as exc:
        return EXIT_BAD_INPUT, one_line(exc), False
    return 0, "", True


def _profiles(results: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each route's (element centres, height) from a ``results.h5``."""
    out = {}
    with h5py.File(results, "r") as h5:
        for route in ROUTES:
            group = h5.get(f"stages/update/{route}")
            if group is not None and "height" in group and "element_centres" in group:
                out[route] = (np.asarray(group["element_centres"]), np.asarray(group["height"]))
    return out


def run_campaign(sessions: Sequence[Path], out: Path, options: SessionOptions = SessionOptions(),
                 scheduler: str | None = None,
                 report: Callable[[CampaignRow], None] | None = None,
                 note: Callable[[str], None] | None = None) -> list[CampaignRow]:
    """Analyse every session into its own folder under `out`; a row each, in the sessions' order.

    Parameters
    ----------
    sessions : sequence of Path
        The session files.
    out : Path
        The campaign's folder.
    options : SessionOptions
        What every session's analysis is given (``--config``, ``--set``, ``--from``,
        ``--frames``, ``--allow-external``).
    scheduler : str, optional
        A Dask scheduler's address: each session is one task there.
    report : callable(CampaignRow), optional
        Called as each session ends (in the order they end on a cluster).
    note : callable(str), optional
        Called with each line of what was tidied in `out` before the sessions (a publication
        a killed campaign left half done, finished; its temporary files, removed).

    Returns
    -------
    list of CampaignRow
        One per session, in the sessions' order.

    Raises
    ------
    StorageError
        Before any session runs: `out` holds an unfinished publication that cannot be
        finished, or a folder where a campaign file goes (the message names it).
    FormatError
        Before any session runs: `out` holds a journal that cannot be read.
    """
    # Said now, not after every session has run: the table could not be published.
    for line in tidy(out):
        if note is not None:
            note(line)
    check_places(out, [*PUBLISHED, MANIFEST])
    folders = _folders(sessions, out)
    if scheduler is None:
        statuses = []
        for i, (session, folder) in enumerate(zip(sessions, folders)):
            statuses.append(analyze_one(session, folder, options))
            if report is not None:
                report(_row(sessions[i], folders[i], *statuses[-1]))
    else:
        client, own = connect(scheduler)
        try:
            futures = [client.submit(analyze_one, session, folder, options, pure=False)
                       for session, folder in zip(sessions, folders)]
            index = {f.key: i for i, f in enumerate(futures)}

            def ended(future) -> None:
                if report is not None:
                    i = index[future.key]
                    report(_row(sessions[i], folders[i], *future.result()))

            # watched: a cluster whose workers all leave stops the campaign after a stated wait
            statuses = gather_watched(client, futures, ended)
        finally:
            if own:
                client.close()
    return [_row(s, f, *st) for s, f, st in zip(sessions, folders, statuses)]


def _row(session: Path, folder: Path, status: int, error: str, published: bool | None = None) -> CampaignRow:
    row = CampaignRow(str(session), str(folder), int(status), error)
    # Read what this run published: a run with no trustworthy route published its results (which
    # say why); a failed stage leaves the folder as the run before left it.
    if status == 0 or published:
        try:
            row.summary = read_summary(folder / "results.h5")
            # the profile figure draws only the routes that can be trusted
            row.profiles = {route: profile for route, profile in _profiles(folder / "results.h5").items()
                            if str(row.summary.get(f"{route}_status", STATUS_OK)) == STATUS_OK}
        except (FormatError, OSError) as exc:
            row.status, row.error = -1, f"its results.h5 cannot be read: {exc}"
    return row


def _number(value: Any, scale: float = 1.0, digits: int = 4) -> str:
    try:
        v = float(value) * scale
    except (TypeError, ValueError):
        return ""
    return "" if not math.isfinite(v) else f"{v:.{digits}g}"


def campaign_table(rows: Sequence[CampaignRow]) -> tuple[list[str], list[list[str]]]:
    """The campaign's table: column titles and one row of text per session.

    Parameters
    ----------
    rows : sequence of CampaignRow
        The sessions.

    Returns
    -------
    header : list of str
        Session, status, each identified frequency (Hz), the largest frequency error against
        the truth (%), then each route's E (GPa), anomaly position (m) and depth (mm) and, where
        the truth is known, their errors (position in % of the length, depth and E in %), then
        each route's status (``ok``, or why its figures are not given).
    body : list of list of str
        A row per session; blank where a figure is not known.
    """
    n_modes = max((np.size(r.summary.get("frequencies_hz", [])) for r in rows), default=0)
    header = ["session", "status"] + [f"f{k + 1} (Hz)" for k in range(n_modes)] + ["max frequency error (%)"]
    header += [f"{route} {title}" for route in ROUTES for _, title in ROUTE_COLUMNS]
    header += [f"{route} status" for route in ROUTES]
    body = []
    for r in rows:
        s = r.summary
        line = [r.session, "ok" if r.status == 0 else f"failed ({r.status}): {r.error}"]
        freqs = np.atleast_1d(s.get("frequencies_hz", []))
        line += [_number(freqs[k], digits=6) if k < freqs.size else "" for k in range(n_modes)]
        errors = np.atleast_1d(s.get("frequency_errors", []))
        line.append(_number(np.max(np.abs(errors)), 100.0) if errors.size else "")
        scales = {"E_global": 1e-9, "anomaly_depth_m": 1e3, "position_error": 100.0, "depth_error": 100.0,
                  "E_error": 100.0}
        for route in ROUTES:
            line += [_number(s.get(f"{route}_{name}"), scales.get(name, 1.0)) for name, _ in ROUTE_COLUMNS]
        line += [str(s.get(f"{route}_status", "")) for route in ROUTES]
        body.append(line)
    return header, body


def _profile_png(rows: Sequence[CampaignRow], dpi: int = 110) -> bytes | None:
    """Each session's updated height profile (camera route, else the accelerometers'), as a PNG."""
    # Its own Agg canvas, no pyplot: a library must not change the user's backend.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    found = [(r, r.profiles.get("camera") or r.profiles.get("accelerometer")) for r in rows]
    drawn = [(r, p) for r, p in found if p is not None]
    if not drawn:
        return None
    fig = Figure(figsize=(8, 3.6))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    lines, labels = [], []
    for r, (x, height) in drawn:
        lines += ax.plot(x, height * 1e3, lw=1.2)
        # "$" escaped: a name is text, not mathtext (which may not parse); control characters
        # (no glyph) drawn as spaces; labels given to the legend as they are, so that one
        # starting with "_" is not dropped.
        stem = "".join(" " if unicodedata.category(c) == "Cc" else c for c in Path(r.session).stem)
        labels.append(stem.replace("$", r"\$"))
    ax.set_xlabel("position along the beam (m)")
    ax.set_ylabel("identified height (mm)")
    ax.set_title("identified height profile across the campaign")
    ax.grid(alpha=0.3)
    ax.legend(lines, labels, fontsize=8, ncol=min(4, len(drawn)))
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    return buffer.getvalue()


#: A cell a spreadsheet would read as a formula starts with one of these (OWASP, CSV injection).
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_PLAIN_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def _csv_cell(text: str) -> str:
    """`text` safe in a spreadsheet: a leading ``'`` before formula-like text, numbers unchanged."""
    if text.startswith(_FORMULA_START) and not _PLAIN_NUMBER.fullmatch(text):
        return "'" + text
    return text


def write_campaign(out: Path, rows: Sequence[CampaignRow]) -> list[str]:
    """Write ``campaign.csv``, ``campaign.html`` and ``campaign_profile.png`` into `out`, as one set.

    Parameters
    ----------
    out : Path
        The campaign's folder.
    rows : sequence of CampaignRow
        The sessions.

    Returns
    -------
    list of str
        The files written, relative to `out`.

    Raises
    ------
    StorageError
        When the set cannot be published (`drivers.storage.fileset.FileSet.publish`: a folder where
        a campaign file goes, an earlier publication that cannot be finished, a full disk);
        the previous campaign files are then as they were.
    """
    header, body = campaign_table(rows)
    text = io.StringIO()
    writer = csv.writer(text)
    for line in [header, *body]:
        writer.writerow([_csv_cell(cell) for cell in line])
    png = _profile_png(rows)
    cells = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    lines = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in line) + "</tr>" for line in body)
    figure = ("" if png is None else
              f'<figure><img alt="campaign_profile" src="data:image/png;base64,{base64.b64encode(png).decode()}">'
              "<figcaption>Each session's identified height profile along the beam.</figcaption></figure>")
    page = ("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>fullfield campaign</title>"
            "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
            "td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px}</style></head><body>"
            f"<h1>Campaign of {len(rows)} sessions</h1><table><tr>{cells}</tr>{lines}</table>{figure}"
            "<p>Each session's own report is in its folder.</p></body></html>")
    with FileSet(out) as files:
        files.write_text("campaign.csv", text.getvalue())
        files.write_text("campaign.html", page)
        if png is not None:
            files.write_bytes("campaign_profile.png", png)
        files.publish()
    return ["campaign.csv", "campaign.html"] + (["campaign_profile.png"] if png is not None else [])
