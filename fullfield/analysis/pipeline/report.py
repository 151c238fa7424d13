"""``report.html``: a self-contained page of the analysis with its figures embedded.

`build_report` draws every figure from the stage outputs (so a report can be
rebuilt from a cached ``results.h5``) and returns the PNGs and the HTML; the
CLI writes them. Each figure is a `matplotlib.figure.Figure` on its own Agg canvas: no screen
needed, and neither pyplot's global state nor the user's plotting backend is touched.
"""
from __future__ import annotations

import base64
import functools
import html
import io
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fullfield.analysis.pipeline.inputs import Inputs
from fullfield.analysis.pipeline.outputs import ROUTES, RouteUpdate, StageOutputs
from fullfield.analysis.pipeline.route_status import STATUS_OK, route_warning
from fullfield.analysis.pipeline.runner import RunResult
from fullfield.analysis.pipeline.settings import AnalysisSettings
from fullfield.analysis.pipeline.summary import (AMBIGUOUS_RATIO, END_MARGIN, SECOND_DIP_SEPARATION, largest_reduction,
                                       route_sentence, second_reduction)
from fullfield.drivers.storage.disk_array import row_blocks

__all__ = ["build_report"]

_STYLE = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{font-size:1.2em;margin-top:2em;border-bottom:1px solid #ccc}
table{border-collapse:collapse}td,th{padding:3px 10px;border-bottom:1px solid #eee;text-align:right}
th{background:#f4f4f4}figure{margin:1em 0}figcaption{color:#555;font-size:.9em}
img{max-width:100%}.good{color:#176d2a}.bad{color:#a31515}
.warning{border:2px solid #a31515;background:#fdecea;color:#5a0b0b;padding:.6em 1em;margin:1em 0}
.warning p{margin:.3em 0}
"""


def build_report(inputs: Inputs, settings: AnalysisSettings, result: RunResult) -> tuple[dict[str, bytes], str]:
    """Draw the figures and compose the page.

    The page opens with a warning box when a route is not trusted (``<route>_status`` of the
    summary, `analysis.pipeline.route_status`), and its profile figures leave such a route out.

    Parameters
    ----------
    inputs : analysis.pipeline.Inputs
        The records analysed (their label and video scale are shown).
    settings : analysis.pipeline.AnalysisSettings
        The settings of the run (``report.dpi`` sets the figures' resolution).
    result : analysis.pipeline.RunResult
        The stages' outputs and the summary.

    Returns
    -------
    figures : dict
        Figure name -> PNG bytes.
    html : str
        The page, figures embedded as data URIs.
    """
    out = result.outputs
    dpi = settings.report.dpi
    figures: dict[str, bytes] = {}
    untrusted = _untrusted(result.summary)
    sections: list[str] = [_warnings_section(result.summary), _findings_section(result.summary),
                           _summary_section(inputs, result)]
    plots: list[tuple[str, str, Callable[[StageOutputs, Inputs], Figure | None]]] = [
        ("first_frame", "First frame with the centres of the tracked subsets, and how each was tracked.", _plot_first_frame),
        ("displacement", "Vertical displacement at the location of largest response, and its spectrum.",
         _plot_displacement),
        ("frfs", "FRFs, magnitude and phase: accelerometers (accelerance) and four camera locations "
         "(receptance), from the hammer's force.", _plot_frfs),
        ("stabilization", "Stabilization chart of LSCF on the accelerometer FRFs: each pole by the criteria it "
         "meets between consecutive orders (frequency, damping, shape), the selected poles as red lines, the "
         "FRFs' sum behind (right axis).", _plot_stabilization),
        ("shapes", "Measured shapes (camera and accelerometers) against the updated FE shapes.",
         functools.partial(_plot_shapes, untrusted=untrusted)),
        ("mac", "MAC of the measured camera shapes against the FE model's modes (numbered from 1), before "
         "and after updating.", _plot_mac),
        ("parameters", "Updated height along the beam with its +-2 standard deviation band, the largest "
         "reduction and the next dip elsewhere, and the truth where known; with updating.refine, the "
         "localisation's profile (dotted) and the anomalies it found (shaded), quantified alone; a route that "
         "is not trusted is left out (or, when none is, drawn at the beam's scale).",
         functools.partial(_plot_parameters, untrusted=untrusted)),
        ("modulus", "Updated Young's modulus along the beam with its +-2 standard deviation band, and the "
         "truth where known (when E is updated per element); a route that is not trusted is left out.",
         functools.partial(_plot_modulus, untrusted=untrusted)),
        ("convergence", "Cost of the update per iteration, and the rule that stopped it.", _plot_convergence),
    ]
    for name, caption, plot in plots:
        fig = plot(out, inputs)
        if fig is None:
            continue
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
        figures[name] = buffer.getvalue()
        data = base64.b64encode(figures[name]).decode("ascii")
        sections.append(
            f'<figure><img alt="{name}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
    page = (
        "<!DOCTYPE html><html><head><meta charset='utf-8'>"
        f"<meta name='fullfield-run-id' content='{result.run_id}'><title>fullfield report</title>"
        f"<style>{_STYLE}</style></head><body><h1>fullfield: {html.escape(inputs.label)}</h1>"
        + "\n".join(sections)
        + _run_section(inputs, settings, result)
        + "</body></html>"
    )
    return figures, page


def _subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float], **kw: Any) -> tuple[Figure, Any]:
    """A figure on its own Agg canvas and its axes (as ``pyplot.subplots``, without pyplot)."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kw)


def _untrusted(summary: Mapping[str, Any]) -> dict[str, str]:
    """Route -> its status, for the routes whose answer is not trusted (``<route>_status`` not ok)."""
    return {route: str(summary[f"{route}_status"]) for route in ROUTES
            if f"{route}_status" in summary and str(summary[f"{route}_status"]) != STATUS_OK}


def _warnings_section(summary: Mapping[str, Any]) -> str:
    """The box the page opens with: a sentence per route that is not trusted (empty when all are)."""
    untrusted = _untrusted(summary)
    if not untrusted:
        return ""
    lines = [route_warning(route, status) for route, status in untrusted.items()]
    ran = [route for route in ROUTES if f"{route}_status" in summary]
    if len(untrusted) == len(ran):
        lines.append("No route gave a trustworthy answer: analyze exited with status 3. The figures below "
                     "are shown to find out why, not to be read as results.")
    return ('<div class="warning" role="alert"><h2 style="border:0;margin:0">Warning</h2>'
            + "".join(f"<p>{html.escape(line)}</p>" for line in lines) + "</div>")


def _findings_section(summary: Mapping[str, Any]) -> str:
    """One plain sentence per trusted route of what it found (`analysis.pipeline.summary.route_sentence`)."""
    lines = []
    for route in ROUTES:
        if str(summary.get(f"{route}_status", STATUS_OK)) != STATUS_OK:
            continue
        sentence = route_sentence(summary, route)
        if sentence:
            lines.append(f"<p><b>{html.escape(route.capitalize())}:</b> {html.escape(sentence)}</p>")
    if not lines:
        return ""
    note = ("<p style='color:#555;font-size:.9em'>Intervals are 95 %; the excess compliance is the length of "
            "healthy beam whose bending compliance the anomaly adds (what the modes determine; its depth and width "
            "apart they do not). " + html.escape(str(summary.get("band_reason", ""))) + "; "
            + html.escape(str(summary.get("modes_reason", ""))) + ".</p>")
    return "<h2>Findings</h2>" + "".join(lines) + note


def _summary_section(inputs: Inputs, result: RunResult) -> str:
    s = result.summary
    rows = []
    freqs = np.atleast_1d(s.get("frequencies_hz", []))
    damping = np.atleast_1d(s.get("damping_ratio", []))
    damping_std = np.atleast_1d(s.get("damping_std", np.full(damping.shape, np.nan)))
    errors = np.atleast_1d(s.get("frequency_errors", [np.nan] * len(freqs)))
    for i, (f, z) in enumerate(zip(freqs, damping)):
        err = errors[i] if i < len(errors) else np.nan
        sd = damping_std[i] if i < len(damping_std) else np.nan
        rows.append(f"<tr><td>{i + 1}</td><td>{f:.2f}</td><td>{100 * z:.3f}</td>"
                    f"<td>{'' if np.isnan(sd) else f'{100 * sd:.2g}'}</td>"
                    f"<td>{'' if np.isnan(err) else f'{100 * err:+.3f}'}</td></tr>")
    refinement = str(result.outputs.ema.pole_refinement) if result.outputs.ema is not None else "none"
    table = ("<h2>Identified modes</h2><table><tr><th>mode</th><th>frequency [Hz]</th><th>damping [%]</th>"
             "<th>damping std [%]</th><th>error vs truth [%]</th></tr>" + "".join(rows) + "</table>"
             f"<p>Poles: LSCF on the accelerometers, refinement: {html.escape(refinement)} (the standard "
             "deviation is the refinement's least-squares estimate).</p>")
    route_rows = []
    for route in ("camera", "accelerometer"):
        if f"{route}_E_global" not in s:
            continue
        status = str(s.get(f"{route}_status", STATUS_OK))
        if status != STATUS_OK:
            # No figures from a route that is not trusted: why, and how its update went.
            frequency_miss = np.atleast_1d(s.get(f"{route}_model_frequency_errors", np.nan))
            route_rows.append(
                f"<tr><td>{html.escape(route)}</td><td colspan='6' class='bad' style='text-align:left'>"
                f"not given: {html.escape(status)}</td>"
                f"<td>{100 * np.max(np.abs(frequency_miss)):.3f}</td>"
                f"<td>{html.escape(str(s[f'{route}_iterations']))} ({html.escape(str(s.get(f'{route}_stop_reason', '')))})"
                "</td><td></td><td></td><td></td><td class='bad'>not trusted</td></tr>")
            continue
        second = s.get(f"{route}_second_dip_depth_m", np.nan)
        cells = [route, f"{s[f'{route}_E_global'] / 1e9:.1f}", f"{1000 * s[f'{route}_anomaly_position_m']:.1f}",
                 f"{1000 * s[f'{route}_anomaly_depth_m']:.2f}",
                 f"{1000 * s.get(f'{route}_anomaly_compliance_m', np.nan):.2f}"
                 + (f" ({1000 * s[f'{route}_depth_at_width_m']:.2f} mm deep if "
                    f"{1000 * s['anomaly_width_m']:.1f} mm wide)" if f"{route}_depth_at_width_m" in s else ""),
                 f"{1000 * s.get(f'{route}_element_dip_depth_m', np.nan):.2f} at "
                 f"{1000 * s.get(f'{route}_element_dip_position_m', np.nan):.1f}",
                 "none" if not np.isfinite(second) else
                 f"{1000 * second:.2f} at {1000 * s[f'{route}_second_dip_position_m']:.1f}"
                 + (" (ambiguous)" if s.get(f"{route}_ambiguous") else ""),
                 f"{100 * np.max(np.abs(np.atleast_1d(s.get(f'{route}_model_frequency_errors', np.nan)))):.3f}",
                 f"{s[f'{route}_iterations']} ({s.get(f'{route}_stop_reason', '')})"]
        for key in ("position_error", "depth_error", "E_error"):
            value = s.get(f"{route}_{key}")
            cells.append("" if value is None else f"{100 * value:.2f}")
        cells.append(status)
        route_rows.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
    routes = ("<h2>Updated model</h2><table><tr><th>route</th><th>E [GPa]</th><th>anomaly at [mm]</th>"
              "<th>depth [mm]</th><th>excess compliance [mm of beam]</th><th>deepest element [mm at mm]</th><th>next dip [mm at mm]</th>"
              "<th>model vs measured frequencies, max [%]</th><th>iterations (stop)</th><th>location error [% L]</th><th>depth error [%]</th>"
              "<th>E error [%]</th><th>status</th></tr>" + "".join(route_rows) + "</table>")
    return table + routes


def _plot_first_frame(out: StageOutputs, inputs: Inputs) -> Figure | None:
    dic = out.dic
    if dic is None:
        return None
    frame = np.asarray(dic.first_frame)
    fig, ax = _subplots(figsize=(11, 2.2))
    ax.imshow(frame, cmap="gray", aspect="equal")
    points = np.asarray(dic.points)
    direction = np.asarray(dic.point_direction, dtype=float)
    one_d = np.isfinite(direction[:, 0]) if direction.shape == points.shape else np.zeros(len(points), bool)
    layout = str(dic.point_layout)
    if (~one_d).any():
        ax.plot(points[~one_d, 1], points[~one_d, 0], ".", ms=1.5, color="tab:orange",
                label=f"{int((~one_d).sum())} subsets in 2-D")
    if one_d.any():
        ax.plot(points[one_d, 1], points[one_d, 0], ".", ms=1.5, color="tab:cyan",
                label=f"{int(one_d.sum())} along one direction only (edges, stripes)")
    ax.legend(loc="upper right", fontsize=7, markerscale=4, title=f"placed by {layout}", title_fontsize=7)
    ax.set_xlabel("column [px]")
    ax.set_ylabel("row [px]")
    return fig


def _plot_displacement(out: StageOutputs, inputs: Inputs) -> Figure | None:
    dic = out.dic
    if dic is None:
        return None
    disp = dic.displacement_m
    time = np.asarray(dic.time_s)
    # the location that moves most; a record on disk is read a block of rows at a time
    spread = np.concatenate([np.nanstd(values, axis=1) for _, values in row_blocks(disp)])
    index = int(np.nanargmax(spread))
    x = np.asarray(disp[index]) * 1e6
    fig, (a, b) = _subplots(1, 2, figsize=(11, 3))
    a.plot(time * 1e3, x, lw=0.6)
    a.set_xlabel("time from trigger [ms]")
    a.set_ylabel("displacement [µm]")
    a.set_title(f"at {1000 * float(np.asarray(dic.positions_m)[index]):.1f} mm")
    spectrum = np.abs(np.fft.rfft(np.nan_to_num(x - np.nanmean(x))))
    freq = np.fft.rfftfreq(len(x), d=float(time[1] - time[0]))
    b.semilogy(freq, spectrum + 1e-30, lw=0.6)
    # Six decades below the peak: the zero line and round-off would drag the axis to 1e-10.
    b.set_ylim(max(spectrum.max(), 1e-30) * 1e-6, max(spectrum.max(), 1e-30) * 2)
    b.set_xlabel("frequency [Hz]")
    b.set_ylabel("|X| [a.u.]")
    return fig


def _plot_frfs(out: StageOutputs, inputs: Inputs) -> Figure | None:
    frf = out.frf
    if frf is None:
        return None
    freq = np.asarray(frf.freq)
    fig, axes = _subplots(2, 2, figsize=(11, 5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    names = str(frf.acc_names).split(",")
    positions = np.atleast_1d(frf.acc_positions)
    for i, row in enumerate(np.atleast_2d(frf.acc_frf)):
        name = names[i] if i < len(names) and names[i] else f"acc {i + 1}"
        where = f" at {1000 * positions[i]:.0f} mm" if i < positions.size else ""
        axes[0, 0].semilogy(freq, np.abs(row), lw=0.7, label=name + where)
        axes[1, 0].plot(freq, np.degrees(np.angle(row)), lw=0.6)
    cam = np.atleast_2d(frf.cam_frf)
    x = np.asarray(out.dic.positions_m if out.dic is not None else np.full(cam.shape[0], np.nan))
    for i in np.unique(np.linspace(0, cam.shape[0] - 1, 4).astype(int)):
        axes[0, 1].semilogy(freq, np.abs(cam[i]), lw=0.6, label=f"camera at {1000 * x[i]:.0f} mm")
        axes[1, 1].plot(freq, np.degrees(np.angle(cam[i])), lw=0.5)
    force = frf.force_position
    hit = "" if not np.isfinite(force) else f", force at {1000 * float(force):.0f} mm"
    axes[0, 0].set_title(f"accelerometers (accelerance{hit})", fontsize=9)
    axes[0, 1].set_title("camera (receptance)", fontsize=9)
    axes[0, 0].set_ylabel("|H| [m/s²/N]")
    axes[0, 1].set_ylabel("|H| [m/N]")
    for ax in axes[1]:
        ax.set_ylabel("phase [°]")
        ax.set_yticks([-180, -90, 0, 90, 180])
        ax.set_xlabel("frequency [Hz]")
    for ax in axes[0]:
        ax.legend(fontsize=7)
    return fig


def _plot_stabilization(out: StageOutputs, inputs: Inputs) -> Figure | None:
    ema = out.ema
    if ema is None:
        return None
    fig, ax = _subplots(figsize=(11, 3.8))
    f, order = np.asarray(ema.stab_freq), np.asarray(ema.stab_order)
    shape = np.asarray(ema.stab_stable, bool)
    freq_ok = np.asarray(ema.stab_stable_freq, bool)
    damp_ok = np.asarray(ema.stab_stable_damping, bool)
    # The usual symbols, each pole drawn once by the most criteria it meets.
    all_ok = freq_ok & damp_ok & shape
    groups = [
        (~freq_ok, ".", "0.65", "new pole"),
        (freq_ok & ~damp_ok & ~shape, "_", "tab:blue", "stable in frequency"),
        (freq_ok & damp_ok & ~shape, "x", "tab:orange", "frequency and damping"),
        (freq_ok & shape & ~damp_ok, "^", "tab:purple", "frequency and shape"),
        (all_ok, "o", "tab:green", "stable in all three"),
    ]
    for mask, marker, colour, label in groups:
        if mask.any():
            ax.plot(f[mask], order[mask], marker, ms=4, mfc="none", color=colour, label=label, lw=0)
    for i, fr in enumerate(np.atleast_1d(ema.frequencies_hz)):
        ax.axvline(fr, color="tab:red", lw=0.8, label="selected poles" if i == 0 else None)
    if out.frf is not None:
        twin = ax.twinx()
        freq = np.asarray(out.frf.freq)
        twin.semilogy(freq, np.abs(np.atleast_2d(out.frf.acc_frf)).sum(axis=0), color="0.3", lw=0.5)
        twin.set_ylabel("sum of |accelerance| [m/s²/N]", fontsize=8)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("model order")
    ax.legend(loc="upper left", fontsize=7, ncol=3)
    return fig


def _plot_shapes(out: StageOutputs, inputs: Inputs, untrusted: Mapping[str, str] | None = None) -> Figure | None:
    ema, update, dic, frf = out.ema, out.update, out.dic, out.frf
    if ema is None or update is None or dic is None or frf is None:
        return None
    used = np.atleast_1d(update.modes_used).astype(int)
    shapes = np.atleast_2d(ema.camera_shapes)[used]
    roving = ema.roving_shapes is not None
    acc_all = np.atleast_2d(ema.roving_shapes if ema.roving_shapes is not None else ema.acc_shapes)[used]
    x = np.asarray(dic.positions_m)
    acc_x = np.asarray(frf.roving_positions if roving else frf.acc_positions)
    cam = update.camera
    fig, axes = _subplots(len(used), 1, figsize=(11, 1.9 * len(used)), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        peak = np.max(np.abs(shapes[i]))
        ax.plot(x * 1e3, shapes[i] / peak, ".", ms=2, label="camera")
        if cam is not None:
            fe_x = np.asarray(cam.fe_positions)
            fe = np.atleast_2d(cam.fe_shapes)[i]
            at_camera = np.interp(x, fe_x, fe)
            scale = np.dot(at_camera, shapes[i]) / np.dot(at_camera, at_camera)
            trusted = "camera" not in (untrusted or {})
            ax.plot(fe_x * 1e3, scale * fe / peak, lw=1, color="tab:red" if trusted else "0.6",
                    ls="-" if trusted else ":",
                    label="updated FE (camera route)" if trusted else "updated FE (camera route, not trusted)")
        reference = np.interp(acc_x, x, shapes[i])
        acc = acc_all[i]
        scale = np.dot(reference, acc) / max(np.dot(acc, acc), 1e-300)
        ax.plot(acc_x * 1e3, scale * acc / peak, "s", color="tab:green",
                label="roving hammer" if roving else "accelerometers")
        ax.set_ylabel(f"{float(np.atleast_1d(ema.frequencies_hz)[used[i]]):.0f} Hz")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("position [mm]")
    return fig


def _plot_mac(out: StageOutputs, inputs: Inputs) -> Figure | None:
    cam = out.update.camera if out.update is not None else None
    if cam is None:
        return None
    fig, axes = _subplots(1, 2, figsize=(8, 3.5))
    for ax, matrix, title in zip(axes, (cam.mac_matrix_initial, cam.mac_matrix_final),
                                 ("initial model", "updated model")):
        matrix = np.atleast_2d(matrix)
        image = ax.imshow(matrix, vmin=0, vmax=1, cmap="viridis")
        ax.set_title(title)
        ax.set_xlabel("FE mode")
        ax.set_ylabel("measured mode")
        # Modes numbered from 1, as every modal engineer counts them.
        ax.set_xticks(range(matrix.shape[1]), [str(k + 1) for k in range(matrix.shape[1])])
        ax.set_yticks(range(matrix.shape[0]), [str(k + 1) for k in range(matrix.shape[0])])
        for (r, c), v in np.ndenumerate(matrix):
            ax.text(c, r, f"{v:.2f}", ha="center", va="center", fontsize=7, color="w" if v < 0.5 else "k")
    fig.colorbar(image, ax=axes, shrink=0.8)
    return fig


def _drawn(routes: list[tuple[str, RouteUpdate]], untrusted: Mapping[str, str] | None
           ) -> tuple[list[tuple[str, RouteUpdate]], list[str]]:
    """The routes a profile figure draws, and those it leaves out: a route not trusted is left out
    while another is trusted (a diverged profile is not drawn over a good one); when none is, all."""
    untrusted = untrusted or {}
    trusted = [(route, r) for route, r in routes if route not in untrusted]
    if not trusted:
        return routes, []
    return trusted, [route for route, _ in routes if route in untrusted]


def _beam_scale(ax: Any, curves: list[np.ndarray], bands: list[np.ndarray], reference: float) -> None:
    """Y limits at the beam's scale: the drawn profiles and `reference`, with the bands only as far
    again as the profiles spread (a band of +-150 mm does not hide a 1 mm dip), within 0.25 to 1.75
    times `reference`."""
    values = np.concatenate([np.ravel(np.asarray(c, float)) for c in curves] + [[reference]])
    values = values[np.isfinite(values)]
    low, high = float(values.min()), float(values.max())
    pad = max(0.15 * (high - low), 0.02 * abs(reference))
    low, high = low - pad, high + pad
    edges = np.concatenate([np.ravel(np.asarray(b, float)) for b in bands] + [[low, high]])
    edges = edges[np.isfinite(edges)]
    reach = high - low
    low, high = max(float(edges.min()), low - 0.5 * reach), min(float(edges.max()), high + 0.5 * reach)
    ax.set_ylim(max(low, 0.25 * reference), min(high, 1.75 * reference))


def _left_out_title(ax: Any, left_out: list[str], diagnostic: bool) -> None:
    """Say in the figure which routes it leaves out, or that none drawn is trusted."""
    if left_out:
        ax.set_title(f"not drawn (not trusted): {', '.join(left_out)} route", fontsize=9, color="#a31515")
    elif diagnostic:
        ax.set_title("no route is trusted: drawn to find out why, at the beam's scale", fontsize=9, color="#a31515")


def _plot_parameters(out: StageOutputs, inputs: Inputs, untrusted: Mapping[str, str] | None = None
                     ) -> Figure | None:
    routes, left_out = _drawn(_routes(out), untrusted)
    if not routes:
        return None
    diagnostic = bool(untrusted) and not left_out
    fig, ax = _subplots(figsize=(11, 3.5))
    nominal = inputs.structure.height
    ax.axhline(nominal * 1e3, color="0.5", lw=0.8, ls="--", label="initial")
    truth = inputs.truth or {}
    curves: list[np.ndarray] = []
    bands: list[np.ndarray] = []
    if "element_height" in truth and "element_centres" in truth:
        ax.plot(np.asarray(truth["element_centres"]) * 1e3, np.asarray(truth["element_height"]) * 1e3,
                color="k", lw=1.2, label="true")
        curves.append(np.asarray(truth["element_height"], float) * 1e3)
    span = (END_MARGIN * inputs.structure.length, (1 - END_MARGIN) * inputs.structure.length)
    for route, r in routes:
        x = np.asarray(r.element_centres)
        h = np.asarray(r.height)
        (line,) = ax.plot(x * 1e3, h * 1e3, lw=0.9, label=f"updated ({route})")
        curves.append(h * 1e3)
        if r.localisation_height is not None:
            # Localise, then quantify: the first profile, and where the anomalies were freed.
            ax.plot(x * 1e3, np.asarray(r.localisation_height) * 1e3, lw=0.7, ls=":", color=line.get_color(),
                    label=f"localisation ({route})")
            curves.append(np.asarray(r.localisation_height, float) * 1e3)
            support = np.asarray(r.support if r.support is not None else [], bool)
            if support.size == x.size and support.any():
                ax.fill_between(x * 1e3, 0, 1, where=support, transform=ax.get_xaxis_transform(),
                                color=line.get_color(), alpha=0.07, lw=0)
        if r.height_std is not None:
            # The parameters' spread from the final Gauss-Newton matrix: +-2 standard deviations.
            std = np.asarray(r.height_std)
            ax.fill_between(x * 1e3, (h - 2 * std) * 1e3, (h + 2 * std) * 1e3, color=line.get_color(),
                            alpha=0.2, lw=0, label=f"+-2 std ({route})")
            bands += [(h - 2 * std) * 1e3, (h + 2 * std) * 1e3]
        pos, depth = largest_reduction(x, h, nominal, span=span)
        ax.plot(pos * 1e3, np.interp(pos, x, h) * 1e3, "v", ms=7, color=line.get_color(),
                label=f"largest reduction ({route})")
        second, second_depth = second_reduction(x, h, nominal, pos, SECOND_DIP_SEPARATION * inputs.structure.length,
                                                span=span)
        if np.isfinite(second) and second_depth > 0:
            ax.plot(second * 1e3, np.interp(second, x, h) * 1e3, "v", ms=6, mfc="none", color=line.get_color(),
                    label=f"next dip ({route}{', ambiguous' if second_depth >= AMBIGUOUS_RATIO * depth else ''})")
    _beam_scale(ax, curves, bands, nominal * 1e3)
    _left_out_title(ax, left_out, diagnostic)
    ax.set_xlabel("position [mm]")
    ax.set_ylabel("height [mm]")
    ax.legend(fontsize=8)
    return fig


def _plot_convergence(out: StageOutputs, inputs: Inputs) -> Figure | None:
    routes = _routes(out)
    if not routes:
        return None
    fig, ax = _subplots(figsize=(8, 3))
    for route, r in routes:
        cost = np.asarray(r.cost_history)
        reason = str(r.stop_reason)
        ax.semilogy(np.arange(len(cost)), cost / cost[0], ".-", label=f"{route}: stopped, {reason}")
    ax.set_xlabel("iteration")
    ax.set_ylabel("cost / initial cost")
    ax.legend(fontsize=7)
    return fig


def _plot_modulus(out: StageOutputs, inputs: Inputs, untrusted: Mapping[str, str] | None = None) -> Figure | None:
    """The Young's modulus along the beam, when the update gave each element its own."""
    routes, left_out = _drawn([(route, r) for route, r in _routes(out) if np.ptp(np.asarray(r.E, float)) > 0],
                              untrusted)
    if not routes:
        return None
    diagnostic = bool(untrusted) and not left_out
    fig, ax = _subplots(figsize=(11, 3))
    ax.axhline(inputs.structure.E / 1e9, color="0.5", lw=0.8, ls="--", label="initial")
    truth = inputs.truth or {}
    curves: list[np.ndarray] = []
    bands: list[np.ndarray] = []
    if "element_E" in truth and "element_centres" in truth:
        ax.plot(np.asarray(truth["element_centres"]) * 1e3, np.asarray(truth["element_E"]) / 1e9, color="k",
                lw=1.2, label="true")
        curves.append(np.asarray(truth["element_E"], float) / 1e9)
    for route, r in routes:
        x, e = np.asarray(r.element_centres) * 1e3, np.asarray(r.E, float) / 1e9
        (line,) = ax.plot(x, e, lw=0.9, label=f"updated ({route})")
        curves.append(e)
        if r.E_std is not None:
            std = np.asarray(r.E_std, float) / 1e9
            ax.fill_between(x, e - 2 * std, e + 2 * std, color=line.get_color(), alpha=0.2, lw=0,
                            label=f"+-2 std ({route})")
            bands += [e - 2 * std, e + 2 * std]
    _beam_scale(ax, curves, bands, inputs.structure.E / 1e9)
    _left_out_title(ax, left_out, diagnostic)
    ax.set_xlabel("position [mm]")
    ax.set_ylabel("E [GPa]")
    ax.legend(fontsize=8)
    return fig


def _run_section(inputs: Inputs, settings: AnalysisSettings, result: RunResult) -> str:
    """How the result was made: version, input, time per stage, why each update stopped, settings."""
    from fullfield.analysis.pipeline.settings import settings_yaml
    from fullfield.drivers.version import package_version

    seconds = result.seconds
    ran = ", ".join(f"{name} {seconds[name]:.1f} s" for name in result.recomputed if name in seconds)
    stops = "".join(
        f"<tr><td>{html.escape(route)}</td><td>{int(r.iterations)}</td>"
        f"<td>{html.escape(str(r.stop_reason))}</td></tr>"
        for route, r in _routes(result.outputs))
    rows = [("fullfield version", package_version()), ("input", str(inputs.label)),
            ("input fingerprint", str(inputs.identity)), ("run id", str(result.run_id)),
            ("stages run", ran or "none (all cached)")]
    table = "".join(f"<tr><th>{html.escape(k)}</th><td style='text-align:left'>{html.escape(v)}</td></tr>"
                    for k, v in rows)
    return ("<h2>This run</h2><table>" + table + "</table>"
            + ("<h3>Updates</h3><table><tr><th>route</th><th>iterations</th><th>why it stopped</th></tr>"
               + stops + "</table>" if stops else "")
            + "<h3>Settings</h3><pre>" + html.escape(settings_yaml(settings)) + "</pre>")


def _routes(outputs: StageOutputs) -> list[tuple[str, RouteUpdate]]:
    """The update's routes in `outputs` as (name, outputs) pairs, camera first."""
    return list(outputs.update.routes.items()) if outputs.update is not None else []
