"""Whether one route's update gave an answer to trust, and when not, why, in words.

An update route (camera or accelerometers) gives no headline figures when any of these holds
(`route_status`), each said in the route's status:

- **its update diverged**: the loop stopped because the model's modes no longer paired with
  the measured ones (``"diverged at iteration ..."``), or the objective the iteration watches
  rose by more than `RISE_TOLERANCE` (relative) in its last iteration (the loop keeps that
  last iterate; a rise of round-off size is how a converged run ends under the ``cost`` rule);
- **it hit its iteration cap** before its stopping rule was met (``"reached max_iterations
  ..."``), unless the rule is ``updating.stop: iterations``, where the cap is the rule;
- the same two for the localisation pass of ``updating.refine: anomalies``, whose support the
  final pass rests on;
- **the updated model misses the measured frequencies**: a paired frequency (paired by MAC
  with the camera shapes) more than `FREQUENCY_TOLERANCE` off the measured one, or two
  measured modes paired with one model mode, or parameters that are not finite;
- **it rests on data flagged bad** (`analysis.pipeline.inputs.RecordFlags`): a double hit in
  the record (the force's spectrum has zeros in the band, so the FRFs of every route are
  spoiled there), a DAQ channel within `inputs.OVERLOAD_MARGIN` of its input range (clipped:
  the poles of both routes come from the accelerometers), and, for the accelerometer route, a
  roving-hammer hit that double-hit.

`withhold_figures` then sets the route's figures in the summary to NaN (``False`` for a flag,
as for ``<route>_ambiguous``) and keeps what says how the update went (`KEPT`), and
`no_result_message` says when no route gave an answer (``analyze`` exits 3 then, after
publishing the results and the report that say why).
"""
from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, MutableMapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fullfield.analysis.pipeline.inputs import OVERLOAD_MARGIN, RecordFlags
from fullfield.analysis.pipeline.outputs import RouteUpdate

__all__ = ["FREQUENCY_TOLERANCE", "KEPT", "RISE_TOLERANCE", "STATUS_OK", "RouteStatus", "no_result_message",
           "route_status", "route_warning", "withhold_figures"]

#: The status of a route whose answer can be trusted.
STATUS_OK = "ok"
#: A rise of the watched objective (relative) in the last iteration above which the update diverged.
RISE_TOLERANCE = 1e-2
#: The largest relative miss of a paired model frequency against the measured one (2 %): ten times
#: what the default update leaves over the robustness matrix (at most 0.2 %, docs/accuracy.md), twice
#: what a run on a 150-element mesh that stopped by its rule leaves on the short lab (0.97 %).
FREQUENCY_TOLERANCE = 2e-2
#: Figures of a route (names after ``<route>_``) kept when it is not trusted: how its update went.
KEPT = ("status", "iterations", "stop_reason", "model_frequency_errors", "n_modes")

_ROSE = re.compile(r"\b(cost|objective) rose by ([-+0-9.eE]+)")
_CAP = re.compile(r"reached max_iterations = (\d+)")


@dataclass(frozen=True)
class RouteStatus:
    """Whether a route's answer can be trusted.

    Attributes
    ----------
    trustworthy : bool
        True when none of the rules of this module holds.
    status : str
        `STATUS_OK`, or every reason it is not trusted, in words, ``"; "`` between them.
    reasons : tuple of str
        The reasons one by one (empty when trustworthy).
    """

    trustworthy: bool
    status: str
    reasons: tuple[str, ...] = ()


def route_status(route: RouteUpdate, flags: RecordFlags | None = None, *, name: str = "camera",
                 stop_rule: str = "cost", frequency_tolerance: float = FREQUENCY_TOLERANCE) -> RouteStatus:
    """Whether one route's update can be trusted, by the rules of this module.

    Parameters
    ----------
    route : RouteUpdate
        The route's update: its stop reasons, parameters, frequencies and MACs are read.
    flags : RecordFlags, optional
        What the records say of their quality; None: nothing known.
    name : str
        The route (``"camera"`` or ``"accelerometer"``): a roving hammer's double hits count
        for the accelerometer route only.
    stop_rule : str
        The update's stopping rule (``updating.stop``); with ``"iterations"`` the cap is the rule.
    frequency_tolerance : float
        The largest relative miss of a paired model frequency allowed.

    Returns
    -------
    RouteStatus
        Trustworthy or not, with the reasons in words.
    """
    reasons = _stop_problems(str(route.stop_reason), stop_rule, "the update")
    if route.localisation_stop_reason is not None:
        reasons += _stop_problems(str(route.localisation_stop_reason), stop_rule, "its localisation pass")
    reasons += _model_problems(route, frequency_tolerance)
    reasons += _data_problems(flags or RecordFlags(), name)
    return RouteStatus(not reasons, "; ".join(reasons) or STATUS_OK, tuple(reasons))


def _stop_problems(reason: str, stop_rule: str, what: str) -> list[str]:
    """What the stop reason of one update run says went wrong (empty: it stopped by its rule)."""
    if reason.startswith("diverged"):
        return [f"{what} diverged ({reason})"]
    rose = _ROSE.search(reason)
    if rose is not None:
        try:
            rise = float(rose.group(2))
        except ValueError:
            rise = np.inf
        if not rise <= RISE_TOLERANCE:
            return [f"{what} diverged (the {rose.group(1)} rose by {rise:.2g} in its last iteration)"]
        return []
    cap = _CAP.search(reason)
    if cap is not None and stop_rule != "iterations":
        return [f"{what} hit its iteration cap ({cap.group(1)}) before its stopping rule ({stop_rule}) was met"]
    return []


def _model_problems(route: RouteUpdate, tolerance: float) -> list[str]:
    """Whether the updated model reproduces what it was fitted to (empty: it does)."""
    problems = []
    values = [np.asarray(route.height, float), np.asarray(route.E, float), np.asarray(route.E_global, float)]
    if not all(np.all(np.isfinite(v)) and np.all(v > 0) for v in values):
        problems.append("the updated parameters are not finite and positive")
    mac = np.atleast_2d(np.asarray(route.mac_matrix_final, float))
    measured = np.atleast_1d(np.asarray(route.frequencies_measured, float))
    model = np.atleast_1d(np.asarray(route.frequencies_updated, float))
    if mac.size == 0 or measured.size == 0 or not np.all(np.isfinite(mac)):
        return problems + ["the updated model's modes do not pair with the measured ones"]
    paired = np.argmax(mac, axis=1)[: measured.size]
    if np.unique(paired).size < paired.size:
        problems.append("two measured modes pair with the same mode of the updated model")
    if paired.max() >= model.size:
        return problems + ["the updated model's modes do not pair with the measured ones"]
    miss = np.abs(model[paired] / measured - 1.0)
    if not np.all(miss <= tolerance):
        worst = float(np.nanmax(miss)) if np.any(np.isfinite(miss)) else np.inf
        problems.append(f"the updated model misses the measured frequencies by up to {100 * worst:.2g} % "
                        f"(more than the {100 * tolerance:g} % tolerated)")
    return problems


def _data_problems(flags: RecordFlags, name: str) -> list[str]:
    """What the records' own flags say against this route (empty: nothing known against it)."""
    problems = []
    if flags.double_hit:
        times = ", ".join(f"{1000 * t:.1f}" for t in flags.hit_times)
        problems.append("the record holds a double hit" + (f" (hits at {times} ms from the trigger)" if times else ""))
    if flags.overloaded:
        problems.append(f"DAQ channel{'s' if len(flags.overloaded) > 1 else ''} {', '.join(flags.overloaded)} "
                        f"overloaded (within {100 * OVERLOAD_MARGIN:g} % of the input range)")
    if name == "accelerometer" and flags.roving_double_hits:
        where = ", ".join(f"{1000 * x:.0f} mm" for x in flags.roving_double_hits)
        problems.append(f"the roving hammer double-hit at {where}")
    return problems


def withhold_figures(summary: MutableMapping[str, Any], route: str, status: RouteStatus) -> None:
    """Set ``<route>_status``, and withhold the route's figures when it is not trusted.

    Parameters
    ----------
    summary : mutable mapping
        The summary (`analysis.pipeline.summary.summarise`); changed in place.
    route : str
        The route's name, the prefix of its keys (``"camera"``).
    status : RouteStatus
        Its status (`route_status`).

    Returns
    -------
    None
        ``<route>_status`` is set; when the route is not trusted every other ``<route>_``
        number becomes NaN (an array, NaN of its shape; a flag, False; a text, that it is not
        given), except those in `KEPT`.
    """
    summary[f"{route}_status"] = status.status
    if status.trustworthy:
        return
    prefix = f"{route}_"
    for key, value in list(summary.items()):
        if key.startswith(prefix) and key[len(prefix):] not in KEPT:
            summary[key] = _blank(value, route)


def _blank(value: Any, route: str) -> Any:
    """`value` withheld: NaN for a number, False for a flag, NaN arrays of its shape, text that says so."""
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, (int, float, np.number)):
        return float("nan")
    if isinstance(value, np.ndarray) and value.dtype.kind in "biufc":
        return np.zeros(value.shape, bool) if value.dtype.kind == "b" else np.full(value.shape, np.nan)
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float, np.number)) for v in value):
        return np.full(len(value), np.nan)
    if isinstance(value, str):
        return f"not given: the {route} route is not trusted ({route}_status)"
    return value


def route_warning(route: str, status: str) -> str:
    """The sentence the report opens with for a route that is not trusted.

    Parameters
    ----------
    route : str
        The route (``"camera"``, ``"accelerometer"``).
    status : str
        Its ``<route>_status``.

    Returns
    -------
    str
        E.g. ``"The accelerometer route is not trusted: the update diverged (the objective rose
        by 2.2e+04 in its last iteration). Its figures are not given."``
    """
    return f"The {route} route is not trusted: {status}. Its figures are not given."


def no_result_message(summary: Mapping[str, Any], routes: Iterable[str]) -> str | None:
    """Why no route gave a trustworthy answer, in one line; None when one did (or none ran).

    Parameters
    ----------
    summary : mapping
        The summary, with ``<route>_status`` of each route that ran.
    routes : iterable of str
        The routes to look at, in order.

    Returns
    -------
    str or None
        ``"no route gave a trustworthy answer: camera route: ...; accelerometer route: ..."``.
    """
    ran = [route for route in routes if f"{route}_status" in summary]
    if not ran or any(str(summary[f"{route}_status"]) == STATUS_OK for route in ran):
        return None
    said = " / ".join(f"{route} route: {summary[f'{route}_status']}" for route in ran)
    return (f"no route gave a trustworthy answer ({said}); results.h5 and the report were written and say so "
            "(their figures are withheld)")
