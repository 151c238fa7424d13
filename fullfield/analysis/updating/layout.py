"""Where each updated parameter sits in the vector ``theta``, and how ``theta`` maps to a beam.

The parameters are relative changes ``theta = p / p_initial`` (METHOD.md Sec. 4) of

- ``"E"``: every element's Young's modulus,
- ``"height"``: every element's section height (changes stiffness and mass),
- ``"E_global"``: one factor on all moduli,

or a combination, stacked in the order given (the paper's real experiment:
``("height", "E_global")``, ``n_elements + 1`` values).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.fe import Beam

__all__ = ["PARAMETER_KINDS", "ParameterLayout"]

PARAMETER_KINDS = ("E", "height", "E_global")


class ParameterLayout:
    """The slices of ``theta`` that hold each parameter kind, for one initial model.

    Parameters
    ----------
    model : Beam
        The initial model: its properties are the ``p_initial`` of ``theta = p / p_initial``.
    parameters : str or sequence of str
        ``"E"``, ``"height"``, ``"E_global"`` or a combination, each at most once.

    Attributes
    ----------
    kinds : tuple of str
        The parameter kinds, in the order they are stacked in ``theta``.
    slices : dict of str to slice
        Where each kind sits in ``theta``.
    size : int
        Length of ``theta``: ``n_elements`` per per-element kind, 1 for ``"E_global"``.

    Raises
    ------
    ArgumentError
        On an unknown kind, a repeated kind, or none.
    """

    def __init__(self, model: Beam, parameters: str | Sequence[str]) -> None:
        kinds = (parameters,) if isinstance(parameters, str) else tuple(parameters)
        if not kinds or any(k not in PARAMETER_KINDS for k in kinds) or len(set(kinds)) != len(kinds):
            raise ArgumentError(f"update: parameters {parameters!r} unknown; use one or more of "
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
        """The initial ``theta``: the initial model itself.

        Returns
        -------
        ndarray, shape (size,), float64
            All ones.
        """
        return np.ones(self.size)

    def per_element_mask(self) -> np.ndarray:
        """Which entries of ``theta`` are per-element parameters.

        Returns
        -------
        ndarray, shape (size,), float64
            1 in the ``"E"`` and ``"height"`` slices, 0 in the ``"E_global"`` one.
        """
        mask = np.ones(self.size)
        if "E_global" in self.slices:
            mask[self.slices["E_global"]] = 0.0
        return mask

    def per_element_weights(self, weights: np.ndarray) -> np.ndarray:
        """A weight per element spread over every per-element kind, 0 for the global ones.

        Parameters
        ----------
        weights : ndarray, shape (n_elements,)
            One weight per element of the model.

        Returns
        -------
        ndarray, shape (size,)
        """
        weights = np.asarray(weights, dtype=float)
        out = np.zeros(self.size)
        for k in self.kinds:
            if k != "E_global":
                out[self.slices[k]] = weights
        return out

    def part(self, theta: np.ndarray, kind: str, default: float = 1.0) -> np.ndarray | float:
        """The values of one kind in `theta`, or `default` when that kind is not updated.

        Parameters
        ----------
        theta : ndarray, shape (size,)
            Relative parameters.
        kind : str
            One of `PARAMETER_KINDS`.
        default : float
            Returned when `kind` is not among the updated kinds.

        Returns
        -------
        ndarray, shape (n_elements,) or (1,), or float
        """
        return theta[self.slices[kind]] if kind in self.slices else default

    def beam(self, theta: np.ndarray) -> Beam:
        """The model with the parameters `theta` (shape (size,)).

        Parameters
        ----------
        theta : ndarray, shape (size,)
            Relative parameters.

        Returns
        -------
        Beam
        """
        m = self.model
        e = m.E * self.part(theta, "E") * self.part(theta, "E_global")
        h = m.height * self.part(theta, "height")
        return m.with_parameters(E=e, height=h)

    def physical(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """The physical parameters of `theta`.

        Parameters
        ----------
        theta : ndarray, shape (size,)
            Relative parameters.

        Returns
        -------
        dict of str to ndarray
            ``"E"`` Pa and ``"height"`` m, shape (n_elements,); ``"E_global"`` Pa, shape (1,):
            the factor times the mean initial modulus. Only the kinds updated.
        """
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
        """Standard deviations of the physical parameters, from those of `theta`.

        Parameters
        ----------
        theta : ndarray, shape (size,)
            Relative parameters.
        std_theta : ndarray, shape (size,)
            Their standard deviations.

        Returns
        -------
        dict of str to ndarray
            Same keys, shapes and units as :meth:`physical`.
        """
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

    def chain(self, theta: np.ndarray, d_elem: dict[str, np.ndarray]) -> np.ndarray:
        """Derivatives with respect to ``theta`` from per-element derivatives (chain rule).

        Parameters
        ----------
        theta : ndarray, shape (size,)
            Relative parameters.
        d_elem : dict of str to ndarray, shape (..., n_elements)
            Derivatives with respect to each element's E (``"E"``, per Pa) and height
            (``"height"``, per m), last axis over elements.

        Returns
        -------
        ndarray, shape (..., size)
        """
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
        """First differences between neighbouring elements of each per-element kind.

        Returns
        -------
        ndarray, shape (n_differences, size)
            ``n_elements - 1`` rows per per-element kind.
        """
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
