"""What the scenario benchmarks share: the scenario files, the selection, one recording analysed.

``robustness.py`` and ``coverage_intervals.py`` both record a virtual-lab scenario with ``acquire --sim
--config`` and analyse it with ``analyze``, as a user runs them (subprocesses), and score the
results against the truth the session keeps in /truth. This module holds the parts they share;
it prints nothing and is not a benchmark of its own: the scenario files and their selection, a
scenario's lab checked before it is recorded (acquire's own validation; a notch meant for a node
of a mode checked against the FE model), one scenario recorded and analysed, and the true beam's
profile (its notches, their excess compliance, averages over a window).

A scenario file is a YAML mapping with a ``scenarios`` list (each a mapping: ``name``, ``tags``,
``lab`` overlay on the default virtual lab, ``analysis`` ``--set`` overrides, and what the
benchmark scores) and, optionally, ``include``: other scenario files (paths relative to it) whose
scenarios come first.
"""
from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import yaml

__all__ = ["NODE_TOL_M", "Recorded", "acquire_session", "analyse", "check_scenarios", "element_edges", "element_lengths",
           "lab_of", "last_line", "mode_curvature_nodes", "read_scenarios", "record_and_analyse", "select",
           "true_compliance", "truth_notches", "window_average"]

BIN = Path(sys.executable).parent
#: A ``node_of_mode`` scenario's notch lies this close to the computed curvature node, m.
NODE_TOL_M = 0.002


def read_scenarios(path: Path) -> list[dict]:
    """The scenarios of a scenario file, those of its ``include`` files first.

    Parameters
    ----------
    path : Path
        A scenario file (YAML).

    Returns
    -------
    list of dict
        Each scenario's mapping as written (name, tags, lab, analysis, ...).
    """
    data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    scenarios: list[dict] = []
    for other in data.get("include") or []:
        scenarios += read_scenarios(Path(path).parent / other)
    scenarios += data.get("scenarios") or []
    names = [s["name"] for s in scenarios]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"{path}: scenario names given twice: {twice}")
    return scenarios


def select(scenarios: Sequence[dict], only: str | None) -> list[dict]:
    """The scenarios named in `only` (comma-separated names or tags), all of them without it.

    Parameters
    ----------
    scenarios : sequence of dict
        Scenario mappings (``name``, optional ``tags``).
    only : str or None
        ``"name1,tag2"``: a scenario is kept when its name or one of its tags is listed.

    Returns
    -------
    list of dict
        The kept scenarios, in their order.
    """
    if not only:
        return list(scenarios)
    wanted = set(only.split(","))
    return [s for s in scenarios if s["name"] in wanted or wanted & set(s.get("tags", []))]


def truth_notches(truth: h5py.Group) -> list[dict]:
    """The true notches of a session: /truth/notches (several) or /truth/notch (one).

    Parameters
    ----------
    truth : h5py.Group
        A session's /truth.

    Returns
    -------
    list of dict
        Each notch's attributes (``position``, ``width``, ``depth``, m; ``sides``); empty
        without a notch.
    """
    if "notches" in truth:
        group = truth["notches"]
        return [dict(group[k].attrs) for k in sorted(group, key=int)]
    if "notch" in truth:
        return [dict(truth["notch"].attrs)]
    return []


def last_line(text: str) -> str:
    """The last non-empty line of a command's error output (its one-line message).

    Parameters
    ----------
    text : str
        stderr of a command.

    Returns
    -------
    str
        The last line, or ``"(no message)"``.
    """
    return (text.strip().splitlines() or ["(no message)"])[-1]


def acquire_session(folder: Path, lab: dict | None, quiet_errors: bool = False) -> Path:
    """Record one scenario's lab overlay with ``acquire --sim --config`` into `folder`.

    Parameters
    ----------
    folder : Path
        Where ``lab.yaml`` and ``session.h5`` (and its video) are written.
    lab : dict or None
        The overlay on the default virtual lab.
    quiet_errors : bool
        Do not copy acquire's error output to stderr when it fails.

    Returns
    -------
    Path
        The session file.

    Raises
    ------
    subprocess.CalledProcessError
        When acquire refuses the overlay or fails (its ``stderr`` holds the message).
    """
    path = folder / "lab.yaml"
    path.write_text(yaml.safe_dump(lab or {}), encoding="utf-8")
    session = folder / "session.h5"
    proc = subprocess.run([str(BIN / "acquire"), "--sim", "--config", str(path), "--out", str(session), "--quiet"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if proc.returncode:
        if not quiet_errors:
            sys.stderr.write(proc.stderr)
        raise subprocess.CalledProcessError(proc.returncode, proc.args, stderr=proc.stderr)
    return session


def analyse(session: Path, out: Path, sets: Iterable[str] = (), extra: Sequence[str] = ()) -> subprocess.CompletedProcess:
    """Run ``analyze`` on a session, as a user does.

    Parameters
    ----------
    session : Path
        The session file.
    out : Path
        The results folder.
    sets : iterable of str
        ``--set`` overrides (``"updating.n_modes=4"``).
    extra : sequence of str
        Further arguments (``"--from", "update"``).

    Returns
    -------
    subprocess.CompletedProcess
        With its return code and captured text output.
    """
    command = [str(BIN / "analyze"), str(session), "--out", str(out), "--quiet", *extra]
    for item in sets:
        command += ["--set", item]
    return subprocess.run(command, capture_output=True, text=True)


@dataclass(frozen=True)
class Recorded:
    """One scenario recorded and analysed.

    Attributes
    ----------
    session : Path or None
        The session file (None when acquire refused the overlay).
    results : Path or None
        ``results.h5`` when analyze wrote one (also after a non-zero exit), else None.
    acquire_s, analyze_s : float
        Seconds each command took.
    returncode : int or None
        analyze's exit status (None when it did not run).
    error : str or None
        The one-line message of the command that failed.
    """

    session: Path | None
    results: Path | None
    acquire_s: float
    analyze_s: float
    returncode: int | None
    error: str | None


def record_and_analyse(folder: Path, scenario: dict[str, Any]) -> Recorded:
    """Acquire one scenario and analyse it in `folder` (``session.h5``, ``res/``), never raising on failure.

    Parameters
    ----------
    folder : Path
        An empty folder for the scenario.
    scenario : dict
        Its ``lab`` overlay and ``analysis`` overrides.

    Returns
    -------
    Recorded
        The files and timings; ``error`` holds acquire's or analyze's one-line message.
    """
    start = time.perf_counter()
    try:
        session = acquire_session(folder, scenario.get("lab"), quiet_errors=True)
    except subprocess.CalledProcessError as exc:
        return Recorded(None, None, round(time.perf_counter() - start, 1), 0.0, None,
                        f"acquire: {last_line(exc.stderr or '')}")
    acquired = time.perf_counter()
    proc = analyse(session, folder / "res", scenario.get("analysis") or [])
    done = time.perf_counter()
    results = folder / "res" / "results.h5"
    return Recorded(session, results if results.exists() else None, round(acquired - start, 1),
                    round(done - acquired, 1), proc.returncode, last_line(proc.stderr) if proc.returncode else None)


# -- checking a scenario before it is recorded ---------------------------------------------------
def lab_of(scenario: Mapping[str, Any]) -> Any:
    """The scenario's validated lab config (its overlay merged over the default virtual lab).

    Parameters
    ----------
    scenario : mapping
        A scenario with its ``lab`` overlay.

    Returns
    -------
    fullfield.acquire.config.LabConfig

    Raises
    ------
    fullfield.drivers.errors.ConfigError
        With acquire's one-line message, when the overlay is not a valid lab.
    """
    from fullfield.acquire import config as lab_config
    from fullfield.drivers.config import load_yaml

    data = lab_config.merge(load_yaml(lab_config.default_text(), "<default config>"), scenario.get("lab") or {})
    return lab_config.parse(data, yaml.safe_dump(data, sort_keys=False), f"scenario {scenario['name']}")


def mode_curvature_nodes(mode: int = 3, beam: Any = None) -> list[float]:
    """Where the curvature of a free-free bending mode vanishes (a notch there does not change it).

    Parameters
    ----------
    mode : int
        The elastic mode, 1 the lowest.
    beam : fullfield.analysis.fe.BeamSpec, optional
        The beam (default: the virtual lab's true healthy beam, both accelerometers on it).

    Returns
    -------
    list of float
        The interior curvature nodes, m, ascending (within 2 % of L of the free ends left out).
    """
    from fullfield.analysis.fe import beam_from_spec
    from fullfield.sim.config import SimConfig

    spec = beam if beam is not None else SimConfig(notch=None).beam
    model = beam_from_spec(spec)
    modes = model.modes(mode)
    x = model.node_positions
    curvature = np.gradient(modes.rotation[mode - 1], x)
    sign = np.sign(curvature)
    cross = np.flatnonzero(sign[:-1] * sign[1:] < 0)
    nodes = [float(x[j] - curvature[j] * (x[j + 1] - x[j]) / (curvature[j + 1] - curvature[j])) for j in cross]
    return [z for z in nodes if 0.02 * spec.length < z < 0.98 * spec.length]


def check_scenarios(scenarios: Sequence[Mapping[str, Any]]) -> list[str]:
    """What is wrong with the scenarios before anything is recorded (empty: nothing).

    Every overlay must be a valid lab (acquire's own validation, one line each), and a
    ``node_of_mode`` scenario's notch must lie within `NODE_TOL_M` of a curvature node of that
    mode (:func:`mode_curvature_nodes`).

    Parameters
    ----------
    scenarios : sequence of mapping
        Scenario mappings.

    Returns
    -------
    list of str
        One line per problem, naming the scenario.
    """
    problems = []
    nodes: dict[int, list[float]] = {}
    for s in scenarios:
        try:
            lab = lab_of(s)
        except Exception as exc:  # noqa: BLE001 - report every refusal as acquire does, one line
            problems.append(f"{s['name']}: {str(exc).splitlines()[0]}")
            continue
        mode = s.get("node_of_mode")
        if mode:
            nodes.setdefault(mode, mode_curvature_nodes(mode))
            for n in lab.sim.notches:
                gap = min(abs(n.position - z) for z in nodes[mode])
                if gap > NODE_TOL_M:
                    problems.append(f"{s['name']}: notch at {n.position} m is {gap * 1e3:.1f} mm from mode {mode}'s "
                                    f"nearest curvature node ({', '.join(f'{z:.4f}' for z in nodes[mode])} m)")
    return problems


# -- the true beam's profile -------------------------------------------------------------------
def true_compliance(notches: Sequence[Mapping[str, float]], height: float) -> float:
    """The excess bending compliance of rectangular notches in a beam of uniform E, m.

    Parameters
    ----------
    notches : sequence of mapping
        Each with ``width`` and ``depth`` (m).
    height : float
        The healthy section's height, m.

    Returns
    -------
    float
        ``sum w ((h / (h - d))^3 - 1)`` (the length of healthy beam whose compliance they add).
    """
    return float(sum(float(n["width"]) * ((height / (height - float(n["depth"]))) ** 3 - 1.0) for n in notches))


def element_lengths(centres: np.ndarray) -> np.ndarray:
    """Each element's length from the midpoints between centres (increasing), m.

    Parameters
    ----------
    centres : ndarray, shape (n,)
        Element centres, m.

    Returns
    -------
    ndarray, shape (n,)
    """
    centres = np.asarray(centres, float)
    if centres.size < 2:
        return np.ones_like(centres)
    return np.diff(element_edges(centres))


def element_edges(centres: np.ndarray) -> np.ndarray:
    """The element boundaries from the centres (midpoints, the ends mirrored), m.

    Parameters
    ----------
    centres : ndarray, shape (n,), n >= 2
        Element centres, increasing, m.

    Returns
    -------
    ndarray, shape (n + 1,)
    """
    centres = np.asarray(centres, float)
    return np.concatenate([[centres[0] - (centres[1] - centres[0]) / 2], (centres[1:] + centres[:-1]) / 2,
                           [centres[-1] + (centres[-1] - centres[-2]) / 2]])


def window_average(x: np.ndarray, values: np.ndarray, centres: np.ndarray, lengths: np.ndarray,
                   length: float) -> np.ndarray:
    """A piecewise-constant profile averaged over a window centred on each point.

    Parameters
    ----------
    x : ndarray, shape (n,)
        The profile's element centres, increasing, m.
    values : ndarray, shape (n,)
        Its value on each element (constant over the element).
    centres : ndarray, shape (m,)
        Where the windows are centred, m.
    lengths : ndarray, shape (m,) or scalar
        Each window's length, m (> 0), clipped to ``[0, length]``.
    length : float
        The beam's length, m.

    Returns
    -------
    ndarray, shape (m,)
        The mean of `values` over each window.
    """
    x = np.asarray(x, float)
    values = np.asarray(values, float)
    edges = element_edges(x)
    integral = np.concatenate([[0.0], np.cumsum(values * np.diff(edges))])
    centres = np.asarray(centres, float)
    half = np.broadcast_to(np.asarray(lengths, float), centres.shape) / 2
    lo = np.clip(centres - half, edges[0], min(edges[-1], length))
    hi = np.clip(centres + half, edges[0], min(edges[-1], length))
    width = hi - lo
    mean = (np.interp(hi, edges, integral) - np.interp(lo, edges, integral)) / np.where(width > 0, width, 1.0)
    return np.where(width > 0, mean, np.interp(centres, x, values))
