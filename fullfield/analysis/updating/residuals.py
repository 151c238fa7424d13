"""Measured modes, residuals and location weights for sensitivity-based updating.

Residuals (paper Eqs. 14-15, METHOD.md Secs. 5 and 7), for every measured mode ``i`` paired by
MAC with the numerical mode ``r``:

- eigenvalue: ``z_i = (lambda_r - lambda_hat_i) / lambda_hat_i``;
- shape, location by location, after scaling the measured shape onto the numerical one by the
  modal scale factor (``phi_hat = msf * phi_measured``, held constant in differentiation):
  ``"relative"`` (default): ``z_ij = (phi_rj - phi_hat_ij) / phi_hat_ij``;
  ``"global"`` (Eq. 15 as printed): ``z_ij = (phi_rj - phi_hat_ij) / sqrt(sum phi_hat^2)``.

Weights of the shape residuals (Eqs. 16-18), recomputed at every iteration from the scaled
measured shapes of the set, ``||phi_hat||`` the root of the sum of squares over all its modes
and locations: ``"unitary"`` 1, ``"absolute"`` ``|phi_hat_ij| / ||phi_hat||``, ``"square"``
``phi_hat_ij^2 / ||phi_hat||``, or ``"given"`` (the set's own ``weights``, e.g. reciprocal
noise variances from DIC). Each eigenvalue residual is weighted by the Euclidean norm of its
shape's weights, so that an eigenvalue and its shape count the same. The cost is
``sum w z^2``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.updating.correlation import msf, pair_modes

__all__ = ["NORMALISATIONS", "WEIGHTINGS", "WINDOW_SAMPLES", "MeasuredModes", "SetResiduals", "set_residuals"]

WEIGHTINGS = ("unitary", "absolute", "square", "given")
NORMALISATIONS = ("relative", "global")


#: Samples of the model deflection per measurement window (midpoint rule).
WINDOW_SAMPLES = 8

@dataclass(frozen=True, eq=False)
class MeasuredModes:
    """A set of measured modes at positions along the beam (one sensor system).

    Parameters
    ----------
    frequencies : array_like, shape (n,)
        Natural frequencies, Hz.
    shapes : array_like, shape (n, n_locations)
        Deflection shapes (any scaling, any sign; real).
    positions : array_like, shape (n_locations,)
        Positions along the beam, m.
    weights : array_like, shape (n, n_locations), optional
        For ``weighting="given"``: the reciprocal variance of each measured shape value, in
        1 / (units of ``shapes``)^2 (e.g. from the DIC noise at each point); the residual's
        weight follows from it whatever the normalisation, so that the cost is
        ``sum weights (phi_model / msf - shapes)^2``. See :meth:`noise_weights`.
    label : str
        Name used in messages and results (``"camera"``, ``"accelerometers"``).
    weighting : str, optional
        This set's weighting, overriding the one passed to ``update`` (so that a camera set is
        weighted ``"square"`` and an accelerometer set ``"unitary"``).
    use_frequencies : bool
        Whether this set's eigenvalues enter the residual (turn off for a second set that
        measured the same modes, so that eigenvalues do not count twice).
    noise_std : array_like, shape (n,) or (n, n_locations), optional
        Standard deviation of the shape noise, in the units of ``shapes``; enables the
        discrepancy stopping rule.
    eigenvalue_weight : float
        Factor on the paper's weight of each eigenvalue residual (the Euclidean norm of its
        shape's weights, so that an eigenvalue and its shape count the same). Measured
        frequencies are usually far more precise than camera shapes; a factor above 1 says so.
    window : float
        Length along the beam, m, over which each measured value averages the deflection (a
        DIC subset's length); 0 for point sensors. The model's deflections are averaged over
        the same window (`WINDOW_SAMPLES` points), so that a long subset's smoothing of the
        shapes is not mistaken for a change of the structure.
    rigid_free : bool
        Compare the shapes orthogonally to rigid-body motion: the least-squares straight line
        ``a + b x`` over the locations is removed from the measured shapes and from the model's
        deflections alike (:meth:`compared`) before pairing, scaling and residuals. Rigid and
        suspension motion leaking into measured shapes (a lightly damped pendulum ringing
        through the record) is then ignored, and the elastic content is compared unbiased,
        since the model's values lose the same two components. Needs at least 6 locations
        (a camera, not two accelerometers).
    mode_weights : array_like, shape (n,), optional
        A factor on each mode's shape weights (after the weighting; the eigenvalue weights are
        left as the weighting makes them): e.g. the reciprocal of each shape's noise variance
        relative to the least noisy one, so that a noisier shape counts for less. None: 1.
    """

    frequencies: np.ndarray
    shapes: np.ndarray
    positions: np.ndarray
    weights: np.ndarray | None = None
    label: str = "camera"
    weighting: str | None = None
    use_frequencies: bool = True
    noise_std: np.ndarray | None = None
    eigenvalue_weight: float = 1.0
    window: float = 0.0
    rigid_free: bool = False
    mode_weights: np.ndarray | None = None

    def __post_init__(self) -> None:
        f = np.atleast_1d(np.asarray(self.frequencies, dtype=float))
        s = np.asarray(self.shapes, dtype=float)
        if s.ndim == 1:
            s = s[None]
        x = np.atleast_1d(np.asarray(self.positions, dtype=float))
        where = f"MeasuredModes {self.label!r}"
        if s.ndim != 2 or s.shape != (len(f), len(x)):
            raise ArgumentError(f"{where}: shapes must have shape (n_modes, n_locations) = "
                                f"({len(f)}, {len(x)}), got {s.shape}")
        if not (np.all(np.isfinite(f)) and np.all(f > 0)):
            raise ArgumentError(f"{where}: frequencies must be positive and finite, got {f}")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(x))):
            raise ArgumentError(f"{where}: shapes or positions contain NaN or infinity")
        if np.any(np.all(s == 0, axis=1)):
            raise AnalysisError(f"{where}: mode {int(np.argmax(np.all(s == 0, axis=1)))} is zero "
                                "everywhere")
        object.__setattr__(self, "frequencies", f)
        object.__setattr__(self, "shapes", s)
        object.__setattr__(self, "positions", x)
        if self.weights is not None:
            w = np.asarray(self.weights, dtype=float)
            if w.shape != s.shape or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise ArgumentError(f"{where}: weights must be non-negative, finite and of shape "
                                    f"{s.shape}, got shape {w.shape}")
            object.__setattr__(self, "weights", w)
        if self.weighting is not None and self.weighting not in WEIGHTINGS:
            raise ArgumentError(f"{where}: weighting {self.weighting!r} unknown; use one of "
                                f"{WEIGHTINGS}")
        if not (np.isfinite(self.window) and self.window >= 0):
            raise ArgumentError(f"{where}: window must be >= 0 m, got {self.window!r}")
        if not (np.isfinite(self.eigenvalue_weight) and self.eigenvalue_weight >= 0):
            raise ArgumentError(f"{where}: eigenvalue_weight must be >= 0, got {self.eigenvalue_weight!r}")
        if self.rigid_free and len(x) < 6:
            raise ArgumentError(f"{where}: rigid_free needs at least 6 locations (2 are spent on the "
                                f"rigid-body line), got {len(x)}")
        if self.mode_weights is not None:
            m = np.asarray(self.mode_weights, dtype=float)
            if m.shape != (s.shape[0],) or not (np.all(np.isfinite(m)) and np.all(m > 0)):
                raise ArgumentError(f"{where}: mode_weights must be one positive, finite factor per mode "
                                    f"({s.shape[0]}), got shape {m.shape}")
            object.__setattr__(self, "mode_weights", m)
        if self.noise_std is not None:
            n = np.asarray(self.noise_std, dtype=float)
            n = np.broadcast_to(n[:, None] if n.ndim == 1 else n, s.shape).copy()
            if not (np.all(np.isfinite(n)) and np.all(n > 0)):
                raise ArgumentError(f"{where}: noise_std must be positive and finite")
            object.__setattr__(self, "noise_std", n)

    def estimated_noise(self) -> np.ndarray:
        """Noise standard deviation of each shape, estimated from the data alone.

        For a shape sampled densely enough to be smooth between neighbours, the second
        difference ``s_(j-1) - 2 s_j + s_(j+1)`` is dominated by white noise of variance
        ``6 sigma^2``; the median absolute value (robust to the smooth part and to outliers)
        gives ``sigma``. Meaningful only for dense, evenly spaced locations (a camera).

        Returns
        -------
        ndarray, shape (n,)
            In the units of ``shapes``.
        """
        if self.shapes.shape[1] < 10:
            raise AnalysisError(f"MeasuredModes {self.label!r}: {self.shapes.shape[1]} locations "
                                "are too few to estimate the noise from the data")
        order = np.argsort(self.positions)
        d2 = np.diff(self.shapes[:, order], n=2, axis=1)
        return np.median(np.abs(d2), axis=1) / (0.6745 * np.sqrt(6.0))

    def noise_weights(self) -> "MeasuredModes":
        """A copy weighted ``"given"`` by the reciprocal estimated noise variance of each mode.

        Returns
        -------
        MeasuredModes
        """
        sigma = self.estimated_noise()
        w = np.broadcast_to((1.0 / sigma**2)[:, None], self.shapes.shape).copy()
        return MeasuredModes(frequencies=self.frequencies, shapes=self.shapes,
                             positions=self.positions, weights=w, label=self.label,
                             weighting="given", use_frequencies=self.use_frequencies,
                             noise_std=self.noise_std, eigenvalue_weight=self.eigenvalue_weight,
                             window=self.window, rigid_free=self.rigid_free, mode_weights=self.mode_weights)

    def sample_positions(self, length: float) -> np.ndarray:
        """Where the model is evaluated: each position's window samples, flat, clipped to the beam.

        Parameters
        ----------
        length : float
            Length of the model beam, m; the samples are clipped to ``[0, length]``.

        Returns
        -------
        ndarray, shape (n_locations * k,)
            ``k`` = `WINDOW_SAMPLES` (1 for point sensors), location-major.
        """
        if self.window == 0:
            return self.positions
        offsets = self.window * (np.arange(WINDOW_SAMPLES) + 0.5) / WINDOW_SAMPLES - self.window / 2
        return np.clip(self.positions[:, None] + offsets[None, :], 0.0, length).ravel()

    def window_mean(self, values: np.ndarray, axis: int) -> np.ndarray:
        """Average model values at `sample_positions` back onto the locations, along `axis`.

        Parameters
        ----------
        values : ndarray
            Model values (e.g. deflections or their derivatives) whose axis ``axis`` runs over
            the flat, location-major `sample_positions`, length ``n_locations * k``.
        axis : int
            That axis; it becomes length ``n_locations`` (``values`` is returned as it is for
            point sensors, ``window == 0``).

        Returns
        -------
        ndarray
            `values` with axis `axis` of length ``n_locations``: the mean of each location's
            samples; `values` itself when ``window == 0``.
        """
        if self.window == 0:
            return values
        values = np.moveaxis(values, axis, -1)
        averaged = values.reshape(values.shape[:-1] + (len(self.positions), WINDOW_SAMPLES)).mean(-1)
        return np.moveaxis(averaged, -1, axis)

    def compared(self, values: np.ndarray, axis: int = -1) -> np.ndarray:
        """Values at the locations as the residuals compare them (rigid-body line removed if asked).

        Parameters
        ----------
        values : ndarray
            Values whose axis `axis` runs over the locations (measured shapes, model
            deflections or their derivatives after :meth:`window_mean`).
        axis : int
            The locations' axis.

        Returns
        -------
        ndarray, same shape
            `values` itself, or with ``rigid_free`` their least-squares line ``a + b x`` over the
            locations removed (the projection is linear, so derivatives go through it too).
        """
        if not self.rigid_free:
            return values
        basis = self._rigid_basis()
        values = np.moveaxis(np.asarray(values, dtype=float), axis, -1)
        return np.moveaxis(values - (values @ basis) @ basis.T, -1, axis)

    def model_view(self, values: np.ndarray, axis: int) -> np.ndarray:
        """Model values at `sample_positions` as compared with the measured shapes.

        Parameters
        ----------
        values : ndarray
            Model values whose axis `axis` runs over the flat `sample_positions`.
        axis : int
            That axis; it becomes length ``n_locations``.

        Returns
        -------
        ndarray
            ``compared(window_mean(values, axis), axis)``.
        """
        return self.compared(self.window_mean(values, axis), axis)

    @property
    def compared_shapes(self) -> np.ndarray:
        """The measured shapes as the residuals compare them, shape (n, n_locations)."""
        return self.compared(self.shapes)

    def _rigid_basis(self) -> np.ndarray:
        """Orthonormal basis of the straight lines over the locations, shape (n_locations, 2)."""
        x = self.positions
        q, _ = np.linalg.qr(np.stack([np.ones_like(x), x - x.mean()], axis=1))
        return q

    @property
    def eigenvalues(self) -> np.ndarray:
        """Measured eigenvalues ``(2 pi f)^2``, (rad/s)^2, shape (n,)."""
        return (2.0 * np.pi * self.frequencies) ** 2

    def __len__(self) -> int:
        return len(self.frequencies)


@dataclass(frozen=True, eq=False)
class SetResiduals:
    """Residuals of one measured set against the model at one iteration.

    Attributes
    ----------
    label : str
    pairs : ndarray of int, shape (n,)
        Numerical mode paired with each measured mode.
    eigenvalue : ndarray, shape (n,) or (0,)
        Eigenvalue residuals (empty when the set's frequencies are not used).
    shape : ndarray, shape (n, n_locations)
        Shape residuals.
    eigenvalue_weights : ndarray, shape like ``eigenvalue``
    shape_weights : ndarray, shape (n, n_locations)
    scale : ndarray, shape (n,)
        Divisor of each eigenvalue residual (``lambda_hat``).
    shape_scale : ndarray, shape (n, n_locations)
        Divisor of each shape residual.
    msf : ndarray, shape (n,)
        Modal scale factors applied to the measured shapes.
    mac : ndarray, shape (n,)
        MAC of each pair.
    expected_cost : float or None
        Weighted cost expected from the shape noise alone (needs ``noise_std``).
    """

    label: str
    pairs: np.ndarray
    eigenvalue: np.ndarray
    shape: np.ndarray
    eigenvalue_weights: np.ndarray
    shape_weights: np.ndarray
    scale: np.ndarray
    shape_scale: np.ndarray
    msf: np.ndarray
    mac: np.ndarray
    expected_cost: float | None

    def vector(self) -> np.ndarray:
        """Residuals stacked: eigenvalues then shapes mode by mode.

        Returns
        -------
        ndarray, shape (n_res,)
            ``eigenvalue`` followed by ``shape`` raveled row by row (mode by mode);
            ``n_res = len(eigenvalue) + shape.size``.
        """
        return np.concatenate([self.eigenvalue, self.shape.ravel()])

    def weights(self) -> np.ndarray:
        """Weights in the order of :meth:`vector`.

        Returns
        -------
        ndarray, shape (n_res,)
            ``eigenvalue_weights`` followed by ``shape_weights`` raveled mode by mode.
        """
        return np.concatenate([self.eigenvalue_weights, self.shape_weights.ravel()])

    @property
    def cost(self) -> float:
        """Weighted cost ``sum w z^2`` of this set."""
        return float(np.sum(self.weights() * self.vector() ** 2))


def set_residuals(measured: MeasuredModes, model_eigenvalues: np.ndarray,
                  model_shapes: np.ndarray, weighting: str, normalisation: str,
                  mac_threshold: float) -> SetResiduals:
    """Pair, scale, and form the weighted residuals of one measured set.

    Parameters
    ----------
    measured : MeasuredModes
    model_eigenvalues : ndarray, shape (n_num,)
        (rad/s)^2.
    model_shapes : ndarray, shape (n_num, n_locations)
        Numerical deflections at the measured positions, as `MeasuredModes.model_view` gives
        them (window-averaged, and without their rigid-body line for a ``rigid_free`` set).
    weighting : {"unitary", "absolute", "square", "given"}
        Used unless the set names its own.
    normalisation : {"relative", "global"}
    mac_threshold : float

    Returns
    -------
    SetResiduals
    """
    weighting = measured.weighting or weighting
    if weighting not in WEIGHTINGS:
        raise ArgumentError(f"update: weighting {weighting!r} unknown; use one of {WEIGHTINGS}")
    if normalisation not in NORMALISATIONS:
        raise ArgumentError(f"update: normalisation {normalisation!r} unknown; use one of "
                            f"{NORMALISATIONS}")
    if weighting == "given" and measured.weights is None:
        raise ArgumentError(f"update: weighting 'given' for set {measured.label!r}, which has no "
                            "weights; pass MeasuredModes(weights=...)")
    labels = [f"{measured.label} mode {i} ({f:.1f} Hz)" for i, f in
              enumerate(measured.frequencies)]
    shapes = measured.compared_shapes
    _, pairs = pair_modes(shapes, model_shapes, threshold=mac_threshold, labels=labels)
    num = model_shapes[pairs]
    scale_f = msf(shapes, num)
    hat = scale_f[:, None] * shapes
    norm = np.sqrt(np.sum(hat**2))
    if normalisation == "relative":
        # Guard against exact zeros only (a node hit exactly); the weighting decides the rest.
        tiny = 1e-12 * np.abs(hat).max()
        shape_scale = np.where(np.abs(hat) < tiny, np.where(hat < 0, -tiny, tiny), hat)
    else:
        shape_scale = np.full(hat.shape, norm)
    z_shape = (num - hat) / shape_scale
    if weighting == "unitary":
        w_shape = np.ones_like(hat)
    elif weighting == "absolute":
        w_shape = np.abs(hat) / norm
    elif weighting == "square":
        w_shape = hat**2 / norm
    else:
        # Given weights are reciprocal variances of the measured values (the caller's units):
        # w z^2 = weights (phi / msf - phi_measured)^2, whatever the normalisation.
        w_shape = measured.weights * (shape_scale / scale_f[:, None]) ** 2
    lam_hat = measured.eigenvalues
    if measured.use_frequencies:
        z_lam = (model_eigenvalues[pairs] - lam_hat) / lam_hat
        w_lam = measured.eigenvalue_weight * np.sqrt(np.sum(w_shape**2, axis=1))
    else:
        z_lam = np.zeros(0)
        w_lam = np.zeros(0)
    if measured.mode_weights is not None:
        w_shape = w_shape * measured.mode_weights[:, None]
    expected = None
    if measured.noise_std is not None:
        sigma = np.abs(scale_f)[:, None] * measured.noise_std / np.abs(shape_scale)
        expected = float(np.sum(w_shape * sigma**2))
    mac_pairs = np.sum(num * shapes, axis=1) ** 2 / (np.sum(num**2, axis=1) * np.sum(shapes**2, axis=1))
    return SetResiduals(label=measured.label, pairs=pairs, eigenvalue=z_lam, shape=z_shape,
                        eigenvalue_weights=w_lam, shape_weights=w_shape, scale=lam_hat,
                        shape_scale=shape_scale, msf=scale_f, mac=mac_pairs,
                        expected_cost=expected)
