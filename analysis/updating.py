"""Sensitivity-based finite-element model updating with location-weighted shape residuals.

The parameters are relative changes ``theta = p / p_initial`` (METHOD.md Sec. 4) of

- ``"E"``: every element's Young's modulus,
- ``"height"``: every element's section height (changes stiffness and mass),
- ``"E_global"``: one factor on all moduli,

or a combination (the paper's real experiment: ``("height", "E_global")``). Residuals and
weights are those of :mod:`analysis.residuals`; the sensitivities are analytic
(:mod:`analysis.sensitivity`), or forward finite differences of the residuals as an option
(what the paper did).

Step (Eq. 11): ``theta <- theta + (S^T W S + W_tt)^-1 S^T W (z_m - z)``, with ``W`` the
diagonal data weights and ``W_tt`` the Tikhonov weights on the *step*:

- ``"paper"`` (default): ``W_tt = c I`` with ``c = ||w||_2 / sqrt(m)``, so that the Frobenius
  norms of ``W_tt`` and ``W`` are equal;
- a float: ``W_tt = c I`` with that ``c``;
- ``"gcv"`` / ``"lcurve"``: ``c`` chosen at each iteration, on the linearised problem, by
  generalized cross-validation or by the corner (largest curvature) of the L-curve;
- ``"smooth"`` / ``"tv"``: a prior on theta itself along the beam, beside the step penalty
  ``step_damping * c I``: ``c s |D theta|^2`` (smoothness) or ``c s sum sqrt((D theta)^2 +
  eps^2)`` (total variation, by iteratively reweighted least squares; keeps sharp edges),
  ``D`` the first differences of each per-element parameter between neighbouring elements,
  ``c`` as for ``"paper"``, ``s = smoothness``, ``eps = tv_epsilon``. Unlike the step penalty
  these do not fade as the iteration proceeds.

Parameters are kept physical: no step may take a parameter below half its current value
(so E > 0 and h > 0 always).

Stopping (the iteration is semi-convergent: with the step penalty it drifts towards the
unregularised fit of the noise if run for long):

- ``"cost"`` (default): stop when the weighted cost falls by less than ``tolerance``
  (relative) in one iteration, or rises;
- ``"discrepancy"``: stop when the cost reaches ``discrepancy_factor`` times the cost expected
  from the noise alone (needs ``noise_std`` on every measured set);
- ``"iterations"``: run ``max_iterations``.
``max_iterations`` bounds all of them. ``UpdateResult.stop_reason`` says which fired.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.linalg as sla

from analysis.errors import AnalysisError
from analysis.fe import Beam
from analysis.residuals import MeasuredModes, SetResiduals, set_residuals
from analysis.sensitivity import modal_sensitivities

__all__ = ["MeasuredModes", "UpdateHistory", "UpdateResult", "update"]

PARAMETER_KINDS = ("E", "height", "E_global")
REGULARISATIONS = ("paper", "gcv", "lcurve", "smooth", "tv")
STOP_RULES = ("cost", "discrepancy", "iterations")


@dataclass(frozen=True, eq=False)
class UpdateHistory:
    """What each iteration did.

    Attributes
    ----------
    cost : ndarray, shape (n_iterations + 1,)
        Weighted cost ``sum w z^2`` at the start and after every iteration.
    theta : ndarray, shape (n_iterations + 1, n_parameters)
        Relative parameters ``p / p_initial``.
    regularisation : ndarray, shape (n_iterations,)
        Tikhonov weight ``c`` used by each step.
    """

    cost: np.ndarray
    theta: np.ndarray
    regularisation: np.ndarray

    def parameters(self, iteration: int, result: "UpdateResult") -> dict[str, np.ndarray]:
        """Physical parameters after ``iteration`` (0: the initial ones)."""
        return result._physical(self.theta[iteration])


@dataclass(frozen=True, eq=False)
class UpdateResult:
    """Outcome of :func:`update`.

    Attributes
    ----------
    parameters : dict of str to ndarray
        ``"E"`` (Pa, shape (n_elements,)), ``"height"`` (m, shape (n_elements,)),
        ``"E_global"`` (Pa, shape (1,): the factor times the mean initial modulus), for those
        updated.
    std : dict of str to ndarray
        Approximate standard deviation of each parameter, same keys and units, from the final
        Gauss-Newton matrix: ``s^2 (S^T W S + W_tt)^-1`` with ``s^2`` the cost over the
        residual degrees of freedom.
    beam : Beam
        The updated model.
    history : UpdateHistory
    residuals : list of SetResiduals
        Final residuals, one per measured set.
    frequencies : ndarray, shape (n_model_modes,)
        Updated model frequencies, Hz, of all the modes computed.
    frequencies_used : dict of str to ndarray
        Per set, the updated frequencies of the modes paired with its measured modes, Hz.
    frequencies_unused : ndarray
        Updated frequencies of the computed modes that no measured mode paired with, Hz.
    iterations : int
    stop_reason : str
    """

    parameters: dict
    std: dict
    beam: Beam
    history: UpdateHistory
    residuals: list
    frequencies: np.ndarray
    frequencies_used: dict
    frequencies_unused: np.ndarray
    iterations: int
    stop_reason: str
    _layout: "_Layout" = field(repr=False)

    @property
    def theta(self) -> np.ndarray:
        """Final relative parameters, shape (n_parameters,)."""
        return self.history.theta[-1]

    @property
    def parameter_history(self) -> dict[str, np.ndarray]:
        """Physical parameters at the start and after every iteration.

        Returns
        -------
        dict of str to ndarray, shape (n_iterations + 1, n) per parameter kind
        """
        steps = [self._layout.physical(t) for t in self.history.theta]
        return {k: np.array([s[k] for s in steps]) for k in self._layout.kinds}

    def _physical(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        return self._layout.physical(theta)


class _Layout:
    """Where each parameter kind sits in theta, and how theta maps to the beam."""

    def __init__(self, model: Beam, parameters) -> None:
        kinds = (parameters,) if isinstance(parameters, str) else tuple(parameters)
        if not kinds or any(k not in PARAMETER_KINDS for k in kinds) or len(set(kinds)) != len(kinds):
            raise AnalysisError(f"update: parameters {parameters!r} unknown; use one or more of "
                                f"{PARAMETER_KINDS}, each once")
        self.kinds = kinds
        self.model = model
        self.slices = {}
        start = 0
        for k in kinds:
            n = 1 if k == "E_global" else model.n_elements
            self.slices[k] = slice(start, start + n)
            start += n
        self.size = start

    def theta0(self) -> np.ndarray:
        return np.ones(self.size)

    def per_element_mask(self) -> np.ndarray:
        """1 for the per-element parameters (E, height), 0 for the global ones, shape (size,)."""
        mask = np.ones(self.size)
        if "E_global" in self.slices:
            mask[self.slices["E_global"]] = 0.0
        return mask

    def part(self, theta, kind, default=1.0):
        return theta[self.slices[kind]] if kind in self.slices else default

    def beam(self, theta: np.ndarray) -> Beam:
        m = self.model
        e = m.E * self.part(theta, "E") * self.part(theta, "E_global")
        h = m.height * self.part(theta, "height")
        return m.with_parameters(E=e, height=h)

    def physical(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        m = self.model
        out = {}
        for k in self.kinds:
            if k == "E":
                out[k] = m.E * self.part(theta, "E") * self.part(theta, "E_global")
            elif k == "height":
                out[k] = m.height * self.part(theta, "height")
            else:
                out[k] = np.array([float(np.mean(m.E)) * float(theta[self.slices[k]][0])])
        return out

    def physical_std(self, theta: np.ndarray, std_theta: np.ndarray) -> dict[str, np.ndarray]:
        m = self.model
        out = {}
        for k in self.kinds:
            s = std_theta[self.slices[k]]
            if k == "E":
                out[k] = m.E * self.part(theta, "E_global") * s
            elif k == "height":
                out[k] = m.height * s
            else:
                out[k] = float(np.mean(m.E)) * s
        return out

    def chain(self, beam: Beam, theta: np.ndarray, d_elem: dict[str, np.ndarray]) -> np.ndarray:
        """Columns d/d theta from per-element derivatives d/dE_e, d/dh_e (last axis)."""
        lead = next(iter(d_elem.values())).shape[:-1]
        out = np.empty(lead + (self.size,))
        for k in self.kinds:
            if k == "E":
                # E_e = E0_e theta_e theta_g: dE_e / dtheta_e = E0_e theta_g.
                out[..., self.slices[k]] = d_elem["E"] * (self.model.E * self.part(theta, "E_global"))
            elif k == "height":
                out[..., self.slices[k]] = d_elem["height"] * self.model.height
            else:
                # dE_e / dtheta_g = E0_e theta_e = E_e / theta_g.
                scale = self.model.E * self.part(theta, "E")
                out[..., self.slices[k]] = (d_elem["E"] @ scale)[..., None]
        return out

    def difference_operator(self) -> np.ndarray:
        """First differences between neighbouring elements of each per-element kind."""
        rows = []
        for k in self.kinds:
            if k == "E_global":
                continue
            s = self.slices[k]
            n = s.stop - s.start
            d = np.zeros((n - 1, self.size))
            i = np.arange(n - 1)
            d[i, s.start + i] = -1.0
            d[i, s.start + i + 1] = 1.0
            rows.append(d)
        return np.vstack(rows) if rows else np.zeros((0, self.size))


def update(model: Beam, measured: MeasuredModes | Sequence[MeasuredModes], parameters="E",
           weighting: str = "square", normalisation: str = "relative",
           regularisation: str | float = "paper", max_iterations: int = 50, stop: str = "cost",
           tolerance: float = 1e-3, discrepancy_factor: float = 1.0, mac_threshold: float = 0.8,
           n_model_modes: int | None = None, sensitivities: str = "analytic",
           smoothness: float = 0.02, tv_epsilon: float = 0.01,
           step_damping: float = 0.2, prior: float = 0.0) -> UpdateResult:
    """Update a beam model to measured modes by weighted, regularised Gauss-Newton steps.

    Parameters
    ----------
    model : Beam
        The initial model (its properties are the ``p_initial`` of ``theta = p / p_initial``).
    measured : MeasuredModes or sequence of MeasuredModes
        One or more measured sets (camera, accelerometers), each paired by MAC on its own
        positions at every iteration, each with its own weighting if it names one.
    parameters : str or tuple of str
        ``"E"``, ``"height"``, ``"E_global"`` or a combination such as
        ``("height", "E_global")``.
    weighting : {"square", "absolute", "unitary", "given"}
        Weighting of the shape residuals of the sets that do not name their own.
    normalisation : {"relative", "global"}
        Shape residual relative to the measured shape at each location (default; the one
        that reproduces the paper's findings) or divided by one global norm (Eq. 15 as printed).
    regularisation : {"paper", "gcv", "lcurve", "smooth"} or float
        Tikhonov weight of the step; see the module documentation.
    max_iterations : int
    stop : {"cost", "discrepancy", "iterations"}
        Stopping rule; see the module documentation.
    tolerance : float
        Relative cost decrease below which ``"cost"`` stops.
    discrepancy_factor : float
        ``"discrepancy"`` stops when the cost is at most this times the noise's expected cost.
    mac_threshold : float
        Smallest MAC of a measured-numerical pair.
    n_model_modes : int, optional
        Elastic modes computed for pairing (default: the most measured in a set, plus 3).
    sensitivities : {"analytic", "finite-difference"}
        Analytic derivatives, or forward differences of the residuals (one model solution per
        parameter, as in the paper; for checking).
    smoothness : float
        Weight ``s`` of the prior of ``"smooth"`` and ``"tv"``, relative to ``c``.
    tv_epsilon : float
        Smoothing of the absolute value in ``"tv"``, in units of theta.
    step_damping : float
        With ``"smooth"`` and ``"tv"``, the step penalty is ``step_damping * c I`` beside the
        prior.

    prior : float
        Weight, relative to the Tikhonov weight ``c``, of a prior that holds every per-element
        parameter near its initial value: ``c * prior * sum_e (theta_e - 1)^2`` joins the cost
        (the global E is exempt). The step penalty alone lets the heights drift with E, since
        the bending modes determine ``E h^2``; the prior keeps known dimensions near nominal
        where the data says nothing (METHOD.md, Sec. 7). 0 (default) switches it off.

    Returns
    -------
    UpdateResult

    Raises
    ------
    AnalysisError
        On an unknown option, a measured mode that pairs with no model mode, a measured set
        outside the beam, or a non-finite step.
    """
    sets = [measured] if isinstance(measured, MeasuredModes) else list(measured)
    if not sets or not all(isinstance(s, MeasuredModes) for s in sets):
        raise AnalysisError("update: measured must be a MeasuredModes or a sequence of them")
    labels = [s.label for s in sets]
    if len(set(labels)) != len(labels):
        raise AnalysisError(f"update: measured sets need distinct labels, got {labels}")
    for s in sets:
        if s.positions.min() < 0 or s.positions.max() > model.length * (1 + 1e-12):
            raise AnalysisError(f"update: set {s.label!r} has positions outside the beam "
                                f"[0, {model.length}] m")
    if isinstance(regularisation, str):
        if regularisation not in REGULARISATIONS:
            raise AnalysisError(f"update: regularisation {regularisation!r} unknown; use one of "
                                f"{REGULARISATIONS} or a positive number")
    elif not (np.isfinite(regularisation) and regularisation > 0):
        raise AnalysisError(f"update: regularisation weight must be positive, got {regularisation!r}")
    if stop not in STOP_RULES:
        raise AnalysisError(f"update: stop {stop!r} unknown; use one of {STOP_RULES}")
    if stop == "discrepancy" and any(s.noise_std is None for s in sets):
        raise AnalysisError("update: stop='discrepancy' needs noise_std on every measured set")
    if sensitivities not in ("analytic", "finite-difference"):
        raise AnalysisError(f"update: sensitivities {sensitivities!r} unknown; use 'analytic' "
                            "or 'finite-difference'")
    if not (isinstance(max_iterations, (int, np.integer)) and max_iterations >= 0):
        raise AnalysisError(f"update: max_iterations must be a non-negative integer, got "
                            f"{max_iterations!r}")
    layout = _Layout(model, parameters)
    n_num = n_model_modes or max(len(s) for s in sets) + 3
    state = _Evaluator(layout, sets, weighting, normalisation, mac_threshold, n_num)

    theta = layout.theta0()
    ev = state.evaluate(theta)
    costs, thetas, regs = [ev.cost], [theta.copy()], []
    reason = f"reached max_iterations = {max_iterations}"
    diff = layout.difference_operator() if regularisation in ("smooth", "tv") else None
    if not (np.isfinite(prior) and prior >= 0):
        raise AnalysisError(f"update: prior weight must be >= 0, got {prior!r}")
    mask = layout.per_element_mask() if prior > 0 else None
    smooth_op = None
    for it in range(max_iterations):
        if sensitivities == "analytic":
            jac = state.jacobian(theta, ev)
        else:
            jac = state.fd_jacobian(theta, ev)
        sw = np.sqrt(ev.w)
        a = jac * sw[:, None]
        b = ev.z * sw
        c = _regularisation_weight(regularisation, ev.w, a, b, layout.size)
        prior_grad = None
        if diff is not None:
            # A prior on theta's roughness along the beam (not only on the step):
            # c s |D theta|^2 ("smooth") or c s sum sqrt((D theta)^2 + eps^2) ("tv", by
            # iteratively reweighted least squares, which keeps sharp edges).
            d_theta = diff @ theta
            omega = (np.ones_like(d_theta) if regularisation == "smooth"
                     else 1.0 / np.sqrt(d_theta**2 + tv_epsilon**2))
            roughness = smoothness * (diff.T @ (omega[:, None] * diff))
            smooth_op = step_damping * np.eye(layout.size) + roughness
            prior_grad = c * (roughness @ theta)
        if mask is not None:
            # Hold per-element parameters near their initial values (theta = 1).
            base = np.eye(layout.size) if smooth_op is None else smooth_op
            smooth_op = base + prior * np.diag(mask)
            pull = c * prior * mask * (theta - 1.0)
            prior_grad = pull if prior_grad is None else prior_grad + pull
        step = _solve_step(a, b, c, smooth_op, prior_grad)
        if not np.all(np.isfinite(step)):
            raise AnalysisError(f"update: iteration {it + 1} gave a non-finite step; the "
                                "sensitivities are degenerate (check the parameters and data)")
        # Keep parameters physical: never below half the current value in one step.
        trial = np.maximum(theta + step, 0.5 * theta)
        try:
            ev_new = state.evaluate(trial)
        except AnalysisError as err:
            # The model has left the data behind (its modes no longer pair): stop on the last
            # iterate that did pair, and say so.
            reason = f"diverged at iteration {it + 1}: {err}"
            break
        theta = trial
        costs.append(ev_new.cost)
        thetas.append(theta.copy())
        regs.append(c)
        change = (costs[-2] - costs[-1]) / max(costs[-2], np.finfo(float).tiny)
        ev = ev_new
        if stop == "cost" and change < tolerance:
            reason = (f"cost rose by {-change:.2e} (relative)" if change < 0 else
                      f"relative cost decrease {change:.2e} < tolerance {tolerance:g}")
            break
        if stop == "discrepancy" and ev.cost <= discrepancy_factor * ev.expected:
            reason = (f"cost {ev.cost:.4g} reached {discrepancy_factor:g} x the noise's expected "
                      f"cost {ev.expected:.4g}")
            break
    # Uncertainty from the final Gauss-Newton matrix.
    jac = state.jacobian(theta, ev)
    sw = np.sqrt(ev.w)
    a = jac * sw[:, None]
    c = regs[-1] if regs else _regularisation_weight(
        "paper" if not isinstance(regularisation, float) else regularisation, ev.w, a,
        ev.z * sw, layout.size)
    std_theta = _std(a, ev.cost, c, smooth_op)
    beam = layout.beam(theta)
    modes = ev.modes
    freqs = modes.frequencies
    used = {r.label: freqs[r.pairs] for r in ev.sets}
    paired = np.unique(np.concatenate([r.pairs for r in ev.sets]))
    unused = np.delete(freqs, paired)
    return UpdateResult(
        parameters=layout.physical(theta), std=layout.physical_std(theta, std_theta), beam=beam,
        history=UpdateHistory(cost=np.array(costs), theta=np.array(thetas),
                              regularisation=np.array(regs)),
        residuals=ev.sets, frequencies=freqs, frequencies_used=used,
        frequencies_unused=unused, iterations=len(regs), stop_reason=reason, _layout=layout)


@dataclass
class _Evaluation:
    beam: Beam
    modes: object
    sets: list
    z: np.ndarray
    w: np.ndarray
    cost: float
    expected: float | None


class _Evaluator:
    """Model residuals and their derivatives at a given theta."""

    def __init__(self, layout, sets, weighting, normalisation, mac_threshold, n_num):
        self.layout = layout
        self.sets = sets
        self.weighting = weighting
        self.normalisation = normalisation
        self.mac_threshold = mac_threshold
        self.n_num = n_num

    def evaluate(self, theta: np.ndarray) -> _Evaluation:
        beam = self.layout.beam(theta)
        modes = beam.modes(self.n_num)
        results = []
        for s in self.sets:
            shapes = _deflections(beam, modes, s)
            results.append(set_residuals(s, modes.eigenvalues, shapes, self.weighting,
                                         self.normalisation, self.mac_threshold))
        z = np.concatenate([r.vector() for r in results])
        w = np.concatenate([r.weights() for r in results])
        expected = None
        if all(r.expected_cost is not None for r in results):
            expected = float(sum(r.expected_cost for r in results))
        return _Evaluation(beam, modes, results, z, w, float(np.sum(w * z * z)), expected)

    def jacobian(self, theta: np.ndarray, ev: _Evaluation) -> np.ndarray:
        """Analytic d z / d theta, shape (n_res, n_parameters)."""
        kinds = []
        if {"E", "E_global"} & set(self.layout.kinds):
            kinds.append("E")
        if "height" in self.layout.kinds:
            kinds.append("height")
        jac = np.empty((len(ev.z), self.layout.size))
        row = 0
        for s, r in zip(self.sets, ev.sets):
            sens = modal_sensitivities(ev.beam, ev.modes, s.sample_positions(ev.beam.length), kinds,
                                       mode_index=r.pairs)
            if s.use_frequencies:
                d_lam = self.layout.chain(ev.beam, theta,
                                          {k: v.eigenvalues for k, v in sens.items()})
                jac[row:row + len(r.pairs)] = d_lam / r.scale[:, None]
                row += len(r.pairs)
            for i in range(len(r.pairs)):
                d_w = self.layout.chain(ev.beam, theta,
                                        {k: s.window_mean(v.deflections[i], 0) for k, v in sens.items()})
                n_loc = d_w.shape[0]
                jac[row:row + n_loc] = d_w / r.shape_scale[i][:, None]
                row += n_loc
        return jac

    def fd_jacobian(self, theta: np.ndarray, ev: _Evaluation, step: float = 1e-6) -> np.ndarray:
        """Forward differences of the residuals, pairing, scaling and weights held fixed."""
        base = self._fixed_residuals(ev.beam, ev.modes, ev)
        jac = np.empty((len(base), self.layout.size))
        ref_m = ev.beam.full_matrices()[1]
        for i in range(self.layout.size):
            t = theta.copy()
            t[i] += step
            beam = self.layout.beam(t)
            modes = beam.modes(self.n_num)
            # Same mode, same sign as the unperturbed one.
            sign = np.sign(np.einsum("ij,ij->i", modes.shapes, (ref_m @ ev.modes.shapes.T).T))
            jac[:, i] = (self._fixed_residuals(beam, modes, ev, sign) - base) / step
        return jac

    def _fixed_residuals(self, beam, modes, ev, sign=None) -> np.ndarray:
        out = []
        for s, r in zip(self.sets, ev.sets):
            shapes = _deflections(beam, modes, s)
            if sign is not None:
                shapes = shapes * sign[:, None]
            num = shapes[r.pairs]
            hat = r.msf[:, None] * s.shapes
            if s.use_frequencies:
                out.append((modes.eigenvalues[r.pairs] - r.scale) / r.scale)
            out.append(((num - hat) / r.shape_scale).ravel())
        return np.concatenate(out)


def _deflections(beam: Beam, modes, measured: MeasuredModes) -> np.ndarray:
    """Model deflections as `measured` sees them (window-averaged), shape (n_modes, n_locations)."""
    return measured.window_mean(beam.deflection_at(modes, measured.sample_positions(beam.length)), 1)


def _regularisation_weight(regularisation, w, a, b, m) -> float:
    """Tikhonov weight c of the step."""
    paper = float(np.linalg.norm(w) / np.sqrt(m))
    if regularisation in ("paper", "smooth", "tv"):
        return paper
    if not isinstance(regularisation, str):
        return float(regularisation)
    # Data-driven: scan c on the linearised step problem min |b + a d|^2 + c |d|^2.
    sig2, beta2 = _spectrum(a, b)
    bb = float(b @ b)
    cs = paper * np.logspace(-6, 4, 61)
    n = len(b)
    resid, norm, trace = [], [], []
    for c in cs:
        f = 1.0 / (sig2 + c)
        resid.append(max(bb - np.sum((2.0 * f - sig2 * f * f) * beta2), 1e-300))
        norm.append(np.sum(sig2 * 0 + beta2 * f * f))
        trace.append(np.sum(sig2 * f))
    resid, norm, trace = map(np.array, (resid, norm, trace))
    if regularisation == "gcv":
        g = resid / np.maximum(n - trace, 1e-12) ** 2
        return float(cs[int(np.argmin(g))])
    # L-curve corner: largest curvature of (log residual, log solution norm) against log c.
    x, y = np.log(resid), np.log(np.maximum(norm, 1e-300))
    t = np.log(cs)
    dx, dy = np.gradient(x, t), np.gradient(y, t)
    ddx, ddy = np.gradient(dx, t), np.gradient(dy, t)
    kappa = (dx * ddy - dy * ddx) / np.maximum((dx * dx + dy * dy) ** 1.5, 1e-300)
    return float(cs[int(np.argmax(kappa[2:-2])) + 2])


def _spectrum(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared singular values of a and squared components of a^T b along them."""
    if a.shape[1] <= a.shape[0]:
        s2, v = np.linalg.eigh(a.T @ a)
        beta = v.T @ (a.T @ b)
    else:
        s2, u = np.linalg.eigh(a @ a.T)
        s2 = np.maximum(s2, 0.0)
        beta = np.sqrt(s2) * (u.T @ b)
    return np.maximum(s2, 0.0), beta**2


def _solve_step(a: np.ndarray, b: np.ndarray, c: float, smooth_op, prior_grad=None
                ) -> np.ndarray:
    """Minimiser of |b + a d|^2 + c d^T R d (+ g^T d), R = I or ``smooth_op``."""
    n, m = a.shape
    if prior_grad is not None:
        h = a.T @ a + c * smooth_op
        return -sla.solve(h, a.T @ b + prior_grad, assume_a="pos")
    if smooth_op is None and m > n:
        # Dual form: (a^T a + c I)^-1 a^T = a^T (a a^T + c I)^-1, an n x n system.
        g = a @ a.T
        g[np.diag_indices(n)] += c
        return -(a.T @ sla.solve(g, b, assume_a="pos"))
    h = a.T @ a
    h += c * (np.eye(m) if smooth_op is None else smooth_op)
    return -sla.solve(h, a.T @ b, assume_a="pos")



def _std(a: np.ndarray, cost: float, c: float, smooth_op) -> np.ndarray:
    """Standard deviations of theta: s^2 (a^T a + c R)^-1, s^2 = cost / (n - trace(hat)).

    With ``R = I`` and more parameters than residuals the inverse's diagonal comes from the
    n x n dual: ``(a^T a + c I)^-1 = (I - a^T G^-1 a) / c``, ``G = a a^T + c I = L L^T``; with
    ``Y = L^-1 a`` the diagonal is ``(1 - |Y_:j|^2) / c`` and ``trace(hat) = |Y|_F^2``.
    """
    n, m = a.shape
    if smooth_op is None and m > n:
        g = a @ a.T
        g[np.diag_indices(n)] += c
        low = sla.cholesky(g, lower=True)
        y = sla.solve_triangular(low, a, lower=True)
        col = np.einsum("ij,ij->j", y, y)
        diag = (1.0 - col) / c
        trace = float(col.sum())
    else:
        h = a.T @ a
        hr = h + c * (np.eye(m) if smooth_op is None else smooth_op)
        factor = sla.cho_factor(hr)
        inv = sla.cho_solve(factor, np.eye(m))
        diag = np.diag(inv)
        trace = float(np.sum(inv * h))
    s2 = cost / max(n - trace, 1.0)
    return np.sqrt(np.maximum(diag, 0.0) * s2)
