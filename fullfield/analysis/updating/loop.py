"""Sensitivity-based finite-element model updating with location-weighted shape residuals.

:func:`update` runs weighted, regularised Gauss-Newton steps (paper Eq. 11) from an initial
beam to one or more measured sets of modes. Its pieces, one module each:

- `layout`: the parameters, relative changes ``theta = p / p_initial`` of every element's E,
  every element's height and/or one global E (METHOD.md Sec. 4);
- `residuals`: eigenvalue and location-weighted shape residuals (Eqs. 14-19), MAC pairing and
  modal scale factors at every iteration;
- `evaluation`: the model's residuals at an iterate and their analytic (or finite-difference)
  derivatives (`sensitivity`);
- `regularisation`: the Tikhonov weight, the priors, the step and the parameters' spread;
- `stopping`: the stopping rules (the iteration is semi-convergent).

Parameters are kept physical: no step may take a parameter below half its current value (so
E > 0 and h > 0 always). When the model's modes stop pairing with the data, the update stops on
the last iterate that paired and says so.
"""
from __future__ import annotations

import difflib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.fe import Beam
from fullfield.analysis.updating.anomalies import nominal_section_scale
from fullfield.analysis.updating.evaluation import Evaluator
from fullfield.analysis.updating.layout import PARAMETER_KINDS, ParameterLayout
from fullfield.analysis.updating.uncertainty import Linearised, ResidualBlock, linearised_uncertainty
from fullfield.analysis.updating.regularisation import (REGULARISATIONS, Penalty, regularisation_weight,
                                              solve_step)
from fullfield.analysis.updating.residuals import NORMALISATIONS, WEIGHTINGS, MeasuredModes, SetResiduals
from fullfield.analysis.updating.stopping import STOP_RULES, stop_reason

__all__ = ["UpdateHistory", "UpdateOptions", "UpdateResult", "residual_blocks", "update"]

SENSITIVITIES = ("analytic", "finite-difference")


@dataclass(frozen=True)
class UpdateOptions:
    """Every choice of :func:`update` but the model and the data, checked when made.

    Parameters
    ----------
    parameters : str or tuple of str
        ``"E"``, ``"height"``, ``"E_global"`` or a combination such as
        ``("height", "E_global")``.
    weighting : {"square", "absolute", "unitary", "given"}
        Weighting of the shape residuals of the sets that do not name their own.
    normalisation : {"relative", "global"}
        Shape residual relative to the measured shape at each location (default; the one
        that reproduces the paper's findings) or divided by one global norm (Eq. 15 as printed).
    regularisation : {"paper", "gcv", "lcurve", "smooth", "tv"} or float
        Tikhonov weight of the step (module `regularisation`).
    max_iterations : int
        Most steps taken, whatever the stopping rule.
    stop : {"cost", "discrepancy", "iterations"}
        Stopping rule (module `stopping`).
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
    prior : float or ndarray, shape (n_elements,)
        Weight, relative to the Tikhonov weight ``c``, of a prior that holds every per-element
        parameter near its initial value: ``c * prior * sum_e (theta_e - 1)^2`` joins the cost
        (the global E is exempt). The step penalty alone lets the heights drift with E, since
        the bending modes determine ``E h^2``; the prior keeps known dimensions near nominal
        where the data says nothing (METHOD.md, Sec. 7). 0 (default) switches it off. An array
        weighs each element on its own (e.g. large away from a located anomaly, 0 inside it).
    hold_median : ndarray of bool, shape (n_elements,), optional
        With ``("height", "E_global")`` updated: after every step the relative heights are
        divided by their median over these elements and the global modulus multiplied by its
        square (`nominal_section_scale`). The bending modes determine ``E h^2``, so the data
        barely see that direction; held, the healthy part of the beam keeps its nominal
        section, the modulus takes what the frequencies say, and the next steps absorb the
        small part (shear, point masses) the rescaling does change. None (default): off.

    Raises
    ------
    ArgumentError
        On an unknown choice or a value out of its range.
    """

    parameters: str | tuple[str, ...] = "E"
    weighting: str = "square"
    normalisation: str = "relative"
    regularisation: str | float = "paper"
    max_iterations: int = 50
    stop: str = "cost"
    tolerance: float = 1e-3
    discrepancy_factor: float = 1.0
    mac_threshold: float = 0.8
    n_model_modes: int | None = None
    sensitivities: str = "analytic"
    smoothness: float = 0.02
    tv_epsilon: float = 0.01
    step_damping: float = 0.2
    prior: float | np.ndarray = 0.0
    hold_median: np.ndarray | None = None

    def __post_init__(self) -> None:
        kinds = (self.parameters,) if isinstance(self.parameters, str) else tuple(self.parameters)
        if not kinds or any(k not in PARAMETER_KINDS for k in kinds) or len(set(kinds)) != len(kinds):
            raise ArgumentError(f"update: parameters {self.parameters!r} unknown; use one or more of "
                                f"{PARAMETER_KINDS}, each once")
        if self.weighting not in WEIGHTINGS:
            raise ArgumentError(f"update: weighting {self.weighting!r} unknown; use one of {WEIGHTINGS}")
        if self.normalisation not in NORMALISATIONS:
            raise ArgumentError(f"update: normalisation {self.normalisation!r} unknown; use one of "
                                f"{NORMALISATIONS}")
        if isinstance(self.regularisation, str):
            if self.regularisation not in REGULARISATIONS:
                raise ArgumentError(f"update: regularisation {self.regularisation!r} unknown; use one of "
                                    f"{REGULARISATIONS} or a positive number")
        elif not (np.isfinite(self.regularisation) and self.regularisation > 0):
            raise ArgumentError(f"update: regularisation weight must be positive, got {self.regularisation!r}")
        if self.stop not in STOP_RULES:
            raise ArgumentError(f"update: stop {self.stop!r} unknown; use one of {STOP_RULES}")
        if self.sensitivities not in SENSITIVITIES:
            raise ArgumentError(f"update: sensitivities {self.sensitivities!r} unknown; use 'analytic' "
                                "or 'finite-difference'")
        if not (isinstance(self.max_iterations, (int, np.integer)) and self.max_iterations >= 0):
            raise ArgumentError(f"update: max_iterations must be a non-negative integer, got "
                                f"{self.max_iterations!r}")
        prior = np.asarray(self.prior, dtype=float)
        if prior.ndim > 1 or not (np.all(np.isfinite(prior)) and np.all(prior >= 0)):
            raise ArgumentError(f"update: prior weight must be >= 0 (a number or one per element), got "
                                f"{self.prior!r}")
        if self.hold_median is not None:
            if not {"height", "E_global"} <= set(kinds):
                raise ArgumentError(f"update: hold_median needs parameters 'height' and 'E_global', got {kinds}")
            mask = np.asarray(self.hold_median)
            if mask.dtype != bool or mask.ndim != 1 or not mask.any():
                raise ArgumentError("update: hold_median must be a 1-D boolean mask selecting at least one element")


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
        """Physical parameters after an iteration.

        Parameters
        ----------
        iteration : int
            0 for the initial parameters, ``k`` for those after the k-th step.
        result : UpdateResult
            The result this history belongs to (it knows the parameter layout).

        Returns
        -------
        dict of str to ndarray
            As :attr:`UpdateResult.parameters`.
        """
        return result.layout.physical(self.theta[iteration])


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
        Standard deviation of each parameter, same keys and units: the linearised sandwich
        covariance with the noise taken from the final residuals, correlated along the beam
        (`analysis.updating.uncertainty`).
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
        Steps taken.
    stop_reason : str
        Which stopping rule ended the iteration, in words.
    layout : ParameterLayout
        Where each parameter kind sits in ``theta``.
    uncertainty : Linearised or None
        The covariance and resolution matrix of ``theta`` at the final iterate
        (`analysis.updating.uncertainty.linearised_uncertainty`).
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
    layout: ParameterLayout = field(repr=False)
    uncertainty: Linearised | None = field(default=None, repr=False)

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
        steps = [self.layout.physical(t) for t in self.history.theta]
        return {k: np.array([s[k] for s in steps]) for k in self.layout.kinds}


def update(model: Beam, measured: MeasuredModes | Sequence[MeasuredModes], options: UpdateOptions | None = None,
           *, on_iteration: Callable[[int, float], None] | None = None, **choices) -> UpdateResult:
    """Update a beam model to measured modes by weighted, regularised Gauss-Newton steps.

    Parameters
    ----------
    model : Beam
        The initial model (its properties are the ``p_initial`` of ``theta = p / p_initial``).
    measured : MeasuredModes or sequence of MeasuredModes
        One or more measured sets (camera, accelerometers), each paired by MAC on its own
        positions at every iteration, each with its own weighting if it names one.
    options : UpdateOptions, optional
        Every other choice; the defaults of `UpdateOptions` when not given.
    on_iteration : callable, optional
        ``on_iteration(iteration, cost)`` after each accepted iteration (1-based), for a
        progress bar; it must not change anything.
    **choices
        Fields of `UpdateOptions` given by name (``parameters=("height", "E_global")``), on top
        of `options`.

    Returns
    -------
    UpdateResult

    Raises
    ------
    ArgumentError
        On an unknown option, measured sets that are not `MeasuredModes` or share a label, a
        measured set outside the beam, or ``stop="discrepancy"`` without noise levels.
    AnalysisError
        On a measured mode that pairs with no model mode at the start, or a non-finite step.
    """
    opts = _options(options, choices)
    sets = [measured] if isinstance(measured, MeasuredModes) else list(measured)
    _check_sets(sets, model, opts)
    layout = ParameterLayout(model, opts.parameters)
    if np.ndim(opts.prior) == 1 and np.shape(opts.prior) != (model.n_elements,):
        raise ArgumentError(f"update: prior has {np.shape(opts.prior)[0]} weights for a model of "
                            f"{model.n_elements} elements")
    if opts.hold_median is not None and np.shape(opts.hold_median) != (model.n_elements,):
        raise ArgumentError(f"update: hold_median has {np.shape(opts.hold_median)[0]} entries for a model of "
                            f"{model.n_elements} elements")
    n_model_modes = opts.n_model_modes or max(len(s) for s in sets) + 3
    evaluator = Evaluator(layout, sets, opts.weighting, opts.normalisation, opts.mac_threshold, n_model_modes)
    penalty = Penalty(layout, opts.regularisation, opts.smoothness, opts.tv_epsilon, opts.step_damping,
                      opts.prior)

    theta = layout.theta0()
    ev = evaluator.evaluate(theta)
    costs, thetas, regs = [ev.cost], [theta.copy()], []
    objectives: list[float] = []
    reason = f"reached max_iterations = {opts.max_iterations}"
    for it in range(opts.max_iterations):
        jac = evaluator.jacobian(theta, ev) if opts.sensitivities == "analytic" else evaluator.fd_jacobian(theta, ev)
        sw = np.sqrt(ev.w)
        a = jac * sw[:, None]
        b = ev.z * sw
        c = regularisation_weight(opts.regularisation, ev.w, a, b, layout.size)
        smooth_op, prior_grad = penalty.terms(theta, c)
        if penalty.active and not objectives:
            objectives.append(ev.cost + penalty.value(theta, c))
        step = solve_step(a, b, c, smooth_op, prior_grad)
        if not np.all(np.isfinite(step)):
            raise AnalysisError(f"update: iteration {it + 1} gave a non-finite step; the "
                                "sensitivities are degenerate (check the parameters and data)")
        # Keep parameters physical: never below half the current value in one step.
        trial = np.maximum(theta + step, 0.5 * theta)
        if opts.hold_median is not None:
            trial = _at_median_section(layout, trial, opts.hold_median)
        try:
            ev_new = evaluator.evaluate(trial)
        except AnalysisError as err:
            # The model has left the data behind (its modes no longer pair): stop on the last
            # iterate that did pair, and say so.
            reason = f"diverged at iteration {it + 1}: {err}"
            break
        theta = trial
        costs.append(ev_new.cost)
        if penalty.active:
            objectives.append(ev_new.cost + penalty.value(theta, c))
        thetas.append(theta.copy())
        regs.append(c)
        ev = ev_new
        if on_iteration is not None:
            on_iteration(it + 1, float(ev.cost))
        why = stop_reason(opts.stop, costs, ev.expected, opts.tolerance, opts.discrepancy_factor,
                          objectives if penalty.active else None)
        if why is not None:
            reason = why
            break
    return _result(evaluator, penalty, opts, theta, ev, costs, thetas, regs, reason)


def _at_median_section(layout: ParameterLayout, theta: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """`theta` with the relative heights' median over `mask` at 1, the global modulus taking the square."""
    out = theta.copy()
    heights = out[layout.slices["height"]]
    k = nominal_section_scale(heights, 1.0, mask)
    out[layout.slices["height"]] = heights / k
    out[layout.slices["E_global"]] *= k ** 2
    return out


def _options(options: UpdateOptions | None, choices: dict) -> UpdateOptions:
    """`options` with `choices` on top, checked."""
    if options is not None and not isinstance(options, UpdateOptions):
        raise ArgumentError(f"update: options must be an UpdateOptions, got {type(options).__name__}")
    known = {f.name for f in fields(UpdateOptions)}
    unknown = sorted(set(choices) - known)
    if unknown:
        named = []
        for name in unknown:
            close = difflib.get_close_matches(name, sorted(known), n=1)
            named.append(f"{name} (did you mean {close[0]}?)" if close else name)
        raise ArgumentError(f"update: unknown option(s) {', '.join(named)}; the options are the fields "
                            f"of UpdateOptions: {', '.join(sorted(known))}")
    base = options or UpdateOptions()
    if not choices:
        return base
    values = {f.name: getattr(base, f.name) for f in fields(UpdateOptions)}
    values.update(choices)
    return UpdateOptions(**values)


def _check_sets(sets: list, model: Beam, opts: UpdateOptions) -> None:
    """Refuse measured sets the update cannot use, before any model is solved."""
    if not sets or not all(isinstance(s, MeasuredModes) for s in sets):
        raise ArgumentError("update: measured must be a MeasuredModes or a sequence of them")
    labels = [s.label for s in sets]
    if len(set(labels)) != len(labels):
        raise ArgumentError(f"update: measured sets need distinct labels, got {labels}")
    for s in sets:
        if s.positions.min() < 0 or s.positions.max() > model.length * (1 + 1e-12):
            raise ArgumentError(f"update: set {s.label!r} has positions outside the beam "
                                f"[0, {model.length}] m")
    if opts.stop == "discrepancy" and any(s.noise_std is None for s in sets):
        raise ArgumentError("update: stop='discrepancy' needs noise_std on every measured set")
    for s in sets:
        if (s.weighting or opts.weighting) == "given" and s.weights is None:
            raise ArgumentError(f"update: weighting 'given' for set {s.label!r}, which has no "
                                "weights; pass MeasuredModes(weights=...)")


def _result(evaluator: Evaluator, penalty: Penalty, opts: UpdateOptions, theta: np.ndarray, ev, costs: list,
            thetas: list, regs: list, reason: str) -> UpdateResult:
    """The result at the final iterate, with the parameters' spread from its Gauss-Newton matrix."""
    layout = evaluator.layout
    jac = evaluator.jacobian(theta, ev)
    sw = np.sqrt(ev.w)
    a = jac * sw[:, None]
    c = regs[-1] if regs else regularisation_weight(
        "paper" if not isinstance(opts.regularisation, float) else opts.regularisation, ev.w, a,
        ev.z * sw, layout.size)
    linearised = linearised_uncertainty(a, ev.z * sw, residual_blocks(ev.sets), c, _prior_curvature(penalty),
                                        _held_direction(layout, opts.hold_median))
    std_theta = linearised.std
    freqs = ev.modes.frequencies
    used = {r.label: freqs[r.pairs] for r in ev.sets}
    paired = np.unique(np.concatenate([r.pairs for r in ev.sets]))
    return UpdateResult(
        parameters=layout.physical(theta), std=layout.physical_std(theta, std_theta), beam=layout.beam(theta),
        history=UpdateHistory(cost=np.array(costs), theta=np.array(thetas), regularisation=np.array(regs)),
        residuals=ev.sets, frequencies=freqs, frequencies_used=used,
        frequencies_unused=np.delete(freqs, paired), iterations=len(regs), stop_reason=reason, layout=layout,
        uncertainty=linearised)


def residual_blocks(sets: Sequence[SetResiduals]) -> list[ResidualBlock]:
    """The residual vector's blocks (`Evaluator.evaluate`'s order): per set its eigenvalues, then each shape.

    Parameters
    ----------
    sets : sequence of SetResiduals
        The final residuals of each measured set.

    Returns
    -------
    list of ResidualBlock
        A set's eigenvalue residuals as one independent block, each of its shapes' residuals
        (along its locations) as one correlated block.
    """
    blocks = []
    row = 0
    for r in sets:
        n_eig = len(r.eigenvalue)
        blocks.append(ResidualBlock(slice(row, row + n_eig), correlated=False))
        row += n_eig
        for _ in range(r.shape.shape[0]):
            blocks.append(ResidualBlock(slice(row, row + r.shape.shape[1]), correlated=True))
            row += r.shape.shape[1]
    return blocks


def _prior_curvature(penalty: Penalty) -> np.ndarray | None:
    """The priors' curvature on theta at the end, without the step penalty (it moves no fixed point)."""
    if penalty.matrix is None or not penalty.active:
        return penalty.matrix
    if penalty.diff is not None:
        return penalty.matrix - penalty.step_damping * np.eye(penalty.size)
    return penalty.matrix


def _held_direction(layout: ParameterLayout, hold: np.ndarray | None) -> np.ndarray | None:
    """The linear form of the held median section: the mean of the held elements' relative heights."""
    if hold is None or "height" not in layout.slices or not np.any(hold):
        return None
    g = np.zeros(layout.size)
    mask = np.asarray(hold, float)
    g[layout.slices["height"]] = mask / mask.sum()
    return g
