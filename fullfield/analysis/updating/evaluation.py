"""The model's residuals against the measured sets at one ``theta``, and their derivatives.

One `Evaluator` serves a whole update: at each iterate it builds the beam, solves its modes,
pairs and scales every measured set (:func:`~analysis.updating.residuals.set_residuals`) and
stacks the weighted residuals; :meth:`Evaluator.jacobian` gives their analytic derivatives
(:mod:`analysis.updating.sensitivity`), :meth:`Evaluator.fd_jacobian` forward differences (what
the paper did; for checking).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fullfield.analysis.fe import Beam, Modes
from fullfield.analysis.updating.layout import ParameterLayout
from fullfield.analysis.updating.residuals import MeasuredModes, SetResiduals, set_residuals
from fullfield.analysis.updating.sensitivity import modal_sensitivities

__all__ = ["Evaluation", "Evaluator", "model_deflections"]


@dataclass
class Evaluation:
    """The model at one iterate and its residuals.

    Attributes
    ----------
    beam : Beam
        The model at this ``theta``.
    modes : Modes
        Its lowest elastic modes.
    sets : list of SetResiduals
        Residuals of each measured set, in the order of the sets.
    z : ndarray, shape (n_residuals,)
        All residuals stacked (set by set: eigenvalues, then shapes mode by mode).
    w : ndarray, shape (n_residuals,)
        Their weights.
    cost : float
        ``sum w z^2``.
    expected : float or None
        The cost the shape noise alone would give (None unless every set has ``noise_std``).
    """

    beam: Beam
    modes: Modes
    sets: list[SetResiduals]
    z: np.ndarray
    w: np.ndarray
    cost: float
    expected: float | None


def model_deflections(beam: Beam, modes: Modes, measured: MeasuredModes) -> np.ndarray:
    """Model deflections as `measured` compares them (averaged over its window, see `model_view`).

    Parameters
    ----------
    beam : Beam
        The model.
    modes : Modes
        Its modes.
    measured : MeasuredModes
        The measured set (its positions and window).

    Returns
    -------
    ndarray, shape (n_modes, n_locations)
        Deflection of each mode at each measured location, m per unit modal coordinate.
    """
    return measured.model_view(beam.deflection_at(modes, measured.sample_positions(beam.length)), 1)


class Evaluator:
    """Model residuals and their derivatives at a given ``theta``.

    Parameters
    ----------
    layout : ParameterLayout
        How ``theta`` maps to the beam.
    sets : sequence of MeasuredModes
        The measured sets.
    weighting : str
        Shape weighting of the sets that do not name their own.
    normalisation : {"relative", "global"}
        Shape-residual normalisation.
    mac_threshold : float
        Smallest MAC of a measured-numerical pair.
    n_model_modes : int
        Elastic modes computed for pairing.
    """

    def __init__(self, layout: ParameterLayout, sets: Sequence[MeasuredModes], weighting: str,
                 normalisation: str, mac_threshold: float, n_model_modes: int) -> None:
        self.layout = layout
        self.sets = list(sets)
        self.weighting = weighting
        self.normalisation = normalisation
        self.mac_threshold = mac_threshold
        self.n_model_modes = n_model_modes

    def evaluate(self, theta: np.ndarray) -> Evaluation:
        """The model at `theta` and its residuals.

        Parameters
        ----------
        theta : ndarray, shape (n_parameters,)
            Relative parameters.

        Returns
        -------
        Evaluation

        Raises
        ------
        AnalysisError
            When a measured mode pairs with no model mode.
        """
        beam = self.layout.beam(theta)
        modes = beam.modes(self.n_model_modes)
        results = []
        for s in self.sets:
            shapes = model_deflections(beam, modes, s)
            results.append(set_residuals(s, modes.eigenvalues, shapes, self.weighting,
                                         self.normalisation, self.mac_threshold))
        z = np.concatenate([r.vector() for r in results])
        w = np.concatenate([r.weights() for r in results])
        expected = None
        known = [r.expected_cost for r in results if r.expected_cost is not None]
        if len(known) == len(results):  # every set has noise levels
            expected = float(sum(known))
        return Evaluation(beam, modes, results, z, w, float(np.sum(w * z * z)), expected)

    def jacobian(self, theta: np.ndarray, ev: Evaluation) -> np.ndarray:
        """Analytic derivatives of the residuals.

        Parameters
        ----------
        theta : ndarray, shape (n_parameters,)
            Relative parameters.
        ev : Evaluation
            The evaluation at `theta` (its pairing and scaling are held).

        Returns
        -------
        ndarray, shape (n_residuals, n_parameters)
            ``d z / d theta``.
        """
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
                d_lam = self.layout.chain(theta, {k: v.eigenvalues for k, v in sens.items()})
                jac[row:row + len(r.pairs)] = d_lam / r.scale[:, None]
                row += len(r.pairs)
            for i in range(len(r.pairs)):
                d_w = self.layout.chain(theta, {k: s.model_view(v.deflections[i], 0) for k, v in sens.items()})
                n_loc = d_w.shape[0]
                jac[row:row + n_loc] = d_w / r.shape_scale[i][:, None]
                row += n_loc
        return jac

    def fd_jacobian(self, theta: np.ndarray, ev: Evaluation, step: float = 1e-6) -> np.ndarray:
        """Forward differences of the residuals, pairing, scaling and weights held fixed.

        Parameters
        ----------
        theta : ndarray, shape (n_parameters,)
            Relative parameters.
        ev : Evaluation
            The evaluation at `theta`.
        step : float
            Step in ``theta``.

        Returns
        -------
        ndarray, shape (n_residuals, n_parameters)
        """
        base = self._fixed_residuals(ev.beam, ev.modes, ev)
        jac = np.empty((len(base), self.layout.size))
        ref_m = ev.beam.full_matrices()[1]
        for i in range(self.layout.size):
            t = theta.copy()
            t[i] += step
            beam = self.layout.beam(t)
            modes = beam.modes(self.n_model_modes)
            # Same mode, same sign as the unperturbed one.
            sign = np.sign(np.einsum("ij,ij->i", modes.shapes, (ref_m @ ev.modes.shapes.T).T))
            jac[:, i] = (self._fixed_residuals(beam, modes, ev, sign) - base) / step
        return jac

    def _fixed_residuals(self, beam: Beam, modes: Modes, ev: Evaluation, sign=None) -> np.ndarray:
        """Residuals of `beam` with the pairing and scaling of `ev`, shape (n_residuals,)."""
        out = []
        for s, r in zip(self.sets, ev.sets):
            shapes = model_deflections(beam, modes, s)
            if sign is not None:
                shapes = shapes * sign[:, None]
            num = shapes[r.pairs]
            hat = r.msf[:, None] * s.compared_shapes
            if s.use_frequencies:
                out.append((modes.eigenvalues[r.pairs] - r.scale) / r.scale)
            out.append(((num - hat) / r.shape_scale).ravel())
        return np.concatenate(out)
