"""The headline figures of one analysis (what ``results.h5``'s /summary holds).

The anomaly found by an update is read off the updated height distribution:
its location is where the height is reduced most (after a moving average over
`SMOOTH_ELEMENTS` elements, so that one noisy element does not decide it) and
its depth is the reduction there below the median updated height of the
searched span, in m (the baseline is the updated beam's own height, not the
nominal one: E and the height trade off, E h^2 being what the bending modes
determine, so a global E a little off lifts or lowers every height alike and
would otherwise read as depth). Beside the depth, its severity: the excess bending compliance
the dip adds, ``integral ((h_base / h)^3 - 1) dx`` over `SECOND_DIP_SEPARATION` of the length
on either side (m: the length of nominal beam whose compliance it adds). Three modes seen
through subsets a few cm long determine this integral far better than the depth and width
apart (a narrow deep notch and a wide shallow one bend the low modes alike; docs/accuracy.md).
Where the user knows the anomaly's width (a saw cut, a machined slot), the depth follows from
the severity (:func:`depth_from_compliance`, settings ``updating.anomaly_width_m``).
The `END_MARGIN` fraction of the
length at each end is left out: at a free end the bending moment of every
mode vanishes, so no modal data determines the height there. Against a simulated session's
/truth, the errors are: location as a fraction of the beam's length, depth
and global E relative to the true values.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.updating import moving_average
from fullfield.analysis.pipeline.inputs import Inputs
from fullfield.analysis.pipeline.route_status import route_status, withhold_figures
from fullfield.analysis.pipeline.outputs import RouteUpdate, StageOutputs
from fullfield.analysis.pipeline.settings import AnalysisSettings

__all__ = ["AMBIGUOUS_RATIO", "END_MARGIN", "INTERVAL_Z", "SECOND_DIP_SEPARATION", "SMOOTH_ELEMENTS",
           "depth_from_compliance", "excess_compliance", "headline", "largest_reduction", "route_sentence",
           "second_reduction", "summarise"]

SMOOTH_ELEMENTS = 5
END_MARGIN = 0.05
#: A second dip counts as another answer when it lies this far (fraction of the length) from the first.
SECOND_DIP_SEPARATION = 0.05
#: The answer is flagged ambiguous when the second dip is at least this fraction of the first.
AMBIGUOUS_RATIO = 0.8


def largest_reduction(positions: np.ndarray, values: np.ndarray, nominal: float,
                      smooth: int = SMOOTH_ELEMENTS, span: tuple[float, float] | None = None) -> tuple[float, float]:
    """Where and by how much `values` drop most below `nominal`.

    Parameters
    ----------
    positions : ndarray, shape (n,)
        Element centres, m.
    values : ndarray, shape (n,)
        Updated per-element values (heights in m).
    nominal : float
        The value without an anomaly.
    smooth : int
        Width of the moving average, elements.
    span : (float, float), optional
        Only positions inside it are searched, m (default: all).

    Returns
    -------
    position : float
        Centre of the largest reduction, m.
    depth : float
        The median of `values` over the span minus the value there (same unit as
        `values`); `nominal` is the baseline where the span holds too few elements.
    """
    values = np.asarray(values, float)
    averaged = moving_average(values, smooth)
    inside = np.ones(values.size, bool) if span is None else (positions >= span[0]) & (positions <= span[1])
    averaged = np.where(inside, averaged, np.inf)
    index = int(np.argmin(averaged))
    baseline = float(np.median(values[inside])) if inside.sum() >= 10 else float(nominal)
    return float(positions[index]), baseline - float(values[index])


def second_reduction(positions: np.ndarray, values: np.ndarray, nominal: float, first: float,
                     separation: float, smooth: int = SMOOTH_ELEMENTS,
                     span: tuple[float, float] | None = None) -> tuple[float, float]:
    """The largest reduction of `values` farther than `separation` from the one at `first`.

    Parameters
    ----------
    positions : ndarray, shape (n,)
        Element centres, m.
    values : ndarray, shape (n,)
        Updated per-element values (heights in m).
    nominal : float
        The value without an anomaly.
    first : float
        Position of the largest reduction (from :func:`largest_reduction`), m.
    separation : float
        Distance from `first` within which the same dip continues, m.
    smooth : int
        Width of the moving average, elements.
    span : (float, float), optional
        Only positions inside it are searched, m (default: all).

    Returns
    -------
    position : float
        Centre of the second reduction, m (NaN when no element is left to search).
    depth : float
        Its depth below the same baseline as :func:`largest_reduction`'s.
    """
    positions = np.asarray(positions, float)
    lo, hi = span if span is not None else (-np.inf, np.inf)
    away = (np.abs(positions - first) > separation) & (positions >= lo) & (positions <= hi)
    if not away.any():
        return float("nan"), float("nan")
    values = np.asarray(values, float)
    averaged = np.where(away, moving_average(values, smooth), np.inf)
    inside = (positions >= lo) & (positions <= hi)
    baseline = float(np.median(values[inside])) if inside.sum() >= 10 else float(nominal)
    index = int(np.argmin(averaged))
    return float(positions[index]), baseline - float(averaged[index])


def excess_compliance(positions: np.ndarray, heights: np.ndarray, centre: float, half_width: float,
                      baseline: float) -> float:
    """The bending compliance a height dip adds, as a length of the baseline beam.

    Parameters
    ----------
    positions : ndarray, shape (n,)
        Element centres, increasing, m.
    heights : ndarray, shape (n,)
        Per-element heights, m (all > 0).
    centre : float
        Centre of the dip, m.
    half_width : float
        The integral runs over ``|x - centre| <= half_width``, m.
    baseline : float
        Height without the dip, m.

    Returns
    -------
    float
        ``integral ((baseline / h)^3 - 1) dx`` over the window, m (0 for a flat profile;
        a notch of width ``w`` cut to height ``h`` gives ``w ((baseline / h)^3 - 1)``).
    """
    positions = np.asarray(positions, float)
    heights = np.asarray(heights, float)
    if positions.size < 2:
        return 0.0
    # Each element's own length, from the midpoints between centres.
    edges = np.concatenate([[positions[0] - (positions[1] - positions[0]) / 2],
                            (positions[1:] + positions[:-1]) / 2,
                            [positions[-1] + (positions[-1] - positions[-2]) / 2]])
    lengths = np.diff(edges)
    window = np.abs(positions - centre) <= half_width
    return float(np.sum(((baseline / heights[window]) ** 3 - 1.0) * lengths[window]))


def depth_from_compliance(compliance: float, width: float, height: float) -> float:
    """The depth of a rectangular notch of known width that adds a given excess compliance.

    Parameters
    ----------
    compliance : float
        Excess compliance, m (:func:`excess_compliance`).
    width : float
        The notch's width along the beam, m, > 0.
    height : float
        The beam's height outside it, m, > 0.

    Returns
    -------
    float
        ``height (1 - (1 + compliance / width)^(-1/3))``, m (0 for no excess compliance).
    """
    if not (width > 0 and height > 0):
        raise ArgumentError(f"depth_from_compliance: width and height must be > 0 m, got {width!r} and {height!r}")
    return float(height * (1.0 - (1.0 + max(float(compliance), 0.0) / width) ** (-1.0 / 3.0)))


#: The intervals of the summary: two-sided 95 % normal bounds.
INTERVAL_Z = 1.96


def headline(route: str, result: RouteUpdate) -> dict[str, Any]:
    """The route's headline figures with their 95 % intervals, as /summary keys.

    Parameters
    ----------
    route : str
        ``"camera"`` or ``"accelerometer"``.
    result : RouteUpdate
        The route's update.

    Returns
    -------
    dict
        ``<route>_n_modes``, ``<route>_E_global_ci`` ([low, high], Pa, when E_global was
        updated with a spread) and, where the update read the anomaly off with its
        uncertainty, ``<route>_anomaly_detected``, ``<route>_anomaly_position_m`` (the
        centroid of the excess compliance; NaN when none is detected) and
        ``<route>_anomaly_position_ci_m``, ``<route>_anomaly_compliance_m`` and
        ``<route>_anomaly_compliance_ci_m`` (m), ``<route>_anomaly_reason``.
    """
    out: dict[str, Any] = {f"{route}_n_modes": int(np.size(result.frequencies_measured))}

    def interval(value: float, std: float | None) -> np.ndarray:
        spread = np.nan if std is None else INTERVAL_Z * float(std)
        return np.array([value - spread, value + spread], float)

    if result.E_global_std is not None:
        out[f"{route}_E_global_ci"] = interval(float(result.E_global), result.E_global_std)
    if result.anomaly_detected is not None:
        position = float(result.anomaly_position_m) if result.anomaly_position_m is not None else np.nan
        compliance = float(result.anomaly_compliance_m) if result.anomaly_compliance_m is not None else np.nan
        out.update({
            f"{route}_anomaly_detected": bool(result.anomaly_detected),
            f"{route}_anomaly_position_m": position,
            f"{route}_anomaly_position_ci_m": interval(position, result.anomaly_position_std_m),
            f"{route}_anomaly_compliance_m": compliance,
            f"{route}_anomaly_compliance_ci_m": interval(compliance, result.anomaly_compliance_std_m),
            f"{route}_anomaly_reason": str(result.anomaly_reason or ""),
        })
    return out


def route_sentence(summary: Mapping[str, Any], route: str) -> str:
    """One plain sentence of what a route found, for the report and the terminal.

    Parameters
    ----------
    summary : mapping
        The run's /summary (`summarise`).
    route : str
        ``"camera"`` or ``"accelerometer"``.

    Returns
    -------
    str
        E.g. "An anomaly at 251 +- 4 mm adds the bending compliance of 16 +- 3 mm of healthy
        beam; E 190.4 +- 0.9 GPa; 4 modes, 0-3200 Hz.", or "No anomaly detected (...)";
        intervals are the 95 % ones; empty when the route has no figures.
    """
    if f"{route}_E_global" not in summary:
        return ""

    def pm(ci: Any, scale: float, digits: int) -> str:
        ci = np.asarray(ci, float)
        if ci.shape != (2,) or not np.all(np.isfinite(ci)):
            return ""
        return f" +- {scale * (ci[1] - ci[0]) / 2:.{digits}f}"

    e = float(summary[f"{route}_E_global"])
    parts = []
    if summary.get(f"{route}_anomaly_detected"):
        position = float(summary[f"{route}_anomaly_position_m"])
        compliance = float(summary[f"{route}_anomaly_compliance_m"])
        parts.append(f"An anomaly at {1e3 * position:.0f}{pm(summary.get(f'{route}_anomaly_position_ci_m'), 1e3, 0)} mm "
                     f"adds the bending compliance of {1e3 * compliance:.1f}"
                     f"{pm(summary.get(f'{route}_anomaly_compliance_ci_m'), 1e3, 1)} mm of healthy beam")
        if f"{route}_depth_at_width_m" in summary and "anomaly_width_m" in summary:
            parts.append(f"depth for a {1e3 * float(summary['anomaly_width_m']):.0f} mm wide notch "
                         f"{1e3 * float(summary[f'{route}_depth_at_width_m']):.2f} mm")
    elif f"{route}_anomaly_detected" in summary:
        parts.append("No anomaly detected (the 95 % interval of the excess compliance over the span holds zero)")
    if np.isfinite(e):
        parts.append(f"E {e / 1e9:.1f}{pm(summary.get(f'{route}_E_global_ci'), 1e-9, 1)} GPa")
    band = np.asarray(summary.get("band_hz", []), float)
    modes = summary.get(f"{route}_n_modes")
    if modes is not None:
        parts.append(f"{int(modes)} modes" + (f", {band[0]:.0f}-{band[1]:.0f} Hz" if band.shape == (2,) else ""))
    return "; ".join(parts) + "." if parts else ""


def summarise(inputs: Inputs, settings: AnalysisSettings, outputs: StageOutputs) -> dict[str, Any]:
    """Headline figures from the stage outputs (and /truth when the session has it).

    Parameters
    ----------
    inputs : Inputs
        The records analysed: their ``structure`` (length and nominal height, m) and
        ``truth`` (a simulated session's true ``notch``, ``E_global`` and ``modes``, or None).
    settings : AnalysisSettings
        The run's settings: only ``updating.anomaly_width_m`` is read (the figures depend on
        the outputs otherwise).
    outputs : StageOutputs
        The stages' outputs; ``ema`` and ``update`` are read, either may be None (not run).

    Returns
    -------
    dict
        Flat mapping of names to scalars or 1-D arrays: ``frequencies_hz``, ``damping_ratio``,
        ``damping_std`` (its standard deviation from the pole refinement; NaN without one)
        and, per updated route (``camera``, ``accelerometer``), ``<route>_E_global`` (Pa),
        ``<route>_anomaly_position_m`` / ``_anomaly_depth_m`` (the largest smoothed height
        reduction, :func:`largest_reduction`), ``<route>_anomaly_compliance_m`` (the excess
        compliance around it, :func:`excess_compliance`), ``<route>_depth_at_width_m`` (the
        depth that compliance means for a notch of ``updating.anomaly_width_m``, when given,
        and that width as ``anomaly_width_m``),
        ``<route>_element_dip_position_m`` /
        ``_element_dip_depth_m`` (the deepest single element; this and the next two from the
        localisation profile when the update quantified the anomalies on their own),
        ``<route>_second_dip_position_m``
        / ``_second_dip_depth_m`` (the largest smoothed dip farther than
        ``SECOND_DIP_SEPARATION`` of the length from the first), ``<route>_ambiguous`` (the
        second dip is at least ``AMBIGUOUS_RATIO`` of the first), ``<route>_model_frequency_errors``
        (the updated model's paired frequencies relative to the measured ones, minus 1),
        ``<route>_iterations``, ``<route>_stop_reason``; against /truth when it is known,
        ``<route>_position_error``, ``_depth_error``, ``_compliance_error`` (a notch of known
        width), ``_E_error`` and ``frequency_errors``.
    """
    ema = outputs.ema
    summary: dict[str, Any] = {
        "frequencies_hz": np.asarray(ema.frequencies_hz if ema is not None else []),
        "damping_ratio": np.asarray(ema.damping_ratio if ema is not None else []),
        "damping_std": np.asarray(ema.damping_std if ema is not None else []),
    }
    if outputs.frf is not None:
        summary["band_hz"] = np.asarray(outputs.frf.band_hz, float)
        summary["band_reason"] = str(outputs.frf.band_reason)
    if outputs.update is not None:
        summary["modes_reason"] = str(outputs.update.modes_reason)
    spec = inputs.structure
    truth = inputs.truth or {}
    known_width = getattr(getattr(settings, "updating", None), "anomaly_width_m", None)
    routes = outputs.update.routes if outputs.update is not None else {}
    for route, result in routes.items():
        positions = np.asarray(result.element_centres)
        span = (END_MARGIN * spec.length, (1.0 - END_MARGIN) * spec.length)
        height = np.asarray(result.height)
        position, depth = largest_reduction(positions, height, spec.height, span=span)
        # The dips beside the largest come from the localisation profile when the anomalies were
        # quantified on their own: the final profile is nominal elsewhere by construction.
        localised = result.localisation_height is not None
        searched = np.asarray(result.localisation_height if localised else height)
        first = largest_reduction(positions, searched, spec.height, span=span) if localised else (position, depth)
        element_position, element_depth = largest_reduction(positions, searched, spec.height, smooth=1, span=span)
        second_position, second_depth = second_reduction(positions, searched, spec.height, first[0],
                                                         SECOND_DIP_SEPARATION * spec.length, span=span)
        summary[f"{route}_E_global"] = float(result.E_global)
        summary[f"{route}_anomaly_position_m"] = position
        summary[f"{route}_anomaly_depth_m"] = depth
        inside = (positions >= span[0]) & (positions <= span[1])
        baseline = float(np.median(height[inside]))
        summary[f"{route}_anomaly_compliance_m"] = excess_compliance(
            positions, height, position, SECOND_DIP_SEPARATION * spec.length, baseline)
        # The headline where the update read it off with its uncertainty (analysis.updating.severity).
        summary.update(headline(route, result))
        if known_width:
            summary["anomaly_width_m"] = float(known_width)
            summary[f"{route}_depth_at_width_m"] = depth_from_compliance(
                summary[f"{route}_anomaly_compliance_m"], float(known_width), baseline)
        # Nothing hidden by the smoothing: the deepest single element, and the next dip elsewhere.
        summary[f"{route}_element_dip_position_m"] = element_position
        summary[f"{route}_element_dip_depth_m"] = element_depth
        summary[f"{route}_second_dip_position_m"] = second_position
        summary[f"{route}_second_dip_depth_m"] = second_depth
        summary[f"{route}_ambiguous"] = bool(first[1] > 0 and second_depth >= AMBIGUOUS_RATIO * first[1])
        paired = np.argmax(np.asarray(result.mac_matrix_final), axis=1)
        measured = np.asarray(result.frequencies_measured, float)
        summary[f"{route}_model_frequency_errors"] = np.asarray(result.frequencies_updated, float)[paired] / measured - 1.0
        summary[f"{route}_iterations"] = int(result.iterations)
        summary[f"{route}_stop_reason"] = str(result.stop_reason)
        notch = truth.get("notch") if isinstance(truth.get("notch"), Mapping) else None
        if notch:
            summary[f"{route}_position_error"] = (abs(summary[f"{route}_anomaly_position_m"] - float(notch["position"]))
                                                  / spec.length)
            summary[f"{route}_depth_error"] = abs(depth - float(notch["depth"])) / float(notch["depth"])
            width = float(notch.get("width", 0.0))
            if width > 0:
                true_compliance = width * ((spec.height / (spec.height - float(notch["depth"]))) ** 3 - 1.0)
                summary[f"{route}_compliance_error"] = (
                    abs(summary[f"{route}_anomaly_compliance_m"] - true_compliance) / true_compliance)
        if "E_global" in truth:
            true_e = float(truth["E_global"])
            summary[f"{route}_E_error"] = abs(summary[f"{route}_E_global"] - true_e) / true_e
    # A route that failed says so: its <route>_status, and no figures (analysis.pipeline.route_status).
    stop_rule = str(getattr(getattr(settings, "updating", None), "stop", "cost"))
    for route, result in routes.items():
        withhold_figures(summary, route, route_status(result, getattr(inputs, "flags", None), name=route,
                                                      stop_rule=stop_rule))
    modes = truth.get("modes")
    if isinstance(modes, Mapping) and "frequencies" in modes:
        kinds = str(modes.get("kinds", "")).split(",")
        true_f = np.asarray(modes["frequencies"], float)
        true_f = true_f[[k == "elastic" for k in kinds]] if len(kinds) == true_f.size else true_f
        found = summary["frequencies_hz"]
        if found.size and true_f.size:
            nearest = true_f[np.argmin(np.abs(true_f[None, :] - found[:, None]), axis=1)]
            summary["frequency_errors"] = (found - nearest) / nearest
    return summary
