"""The true structure of the virtual lab: a finely meshed beam with its anomalies, and its modes.

The true beam is the FE model of the ``sim.beam`` `analysis.fe.BeamSpec`, on a finer mesh
than the model that gets updated. Notches (one or several) and a soft zone become per-element
heights and moduli; an element only partly inside an anomaly gets the compliance-weighted mean
over its length (``1/h**3`` for the height, ``1/E`` for the modulus), which is what a bending
element sees. A smooth soft zone's raised-cosine modulus is averaged the same way, exactly (the
integral of ``1/E(x)`` has a closed form), not sampled at the element centres. The foam pads (springs to ground) turn the two rigid-body modes
of the free beam into the low bounce and rock modes of the suspended one; they
are solved in the span of the rigid-body modes, and their coupling into the
elastic modes is neglected (with the default pads it would shift the bending
frequencies by 1e-7 (mode 1) to 2e-4 (mode 2) relative). This keeps the elastic modes those of
the free-free beam, from `analysis.fe`'s accurate (and repeatable)
free-free solver. With no suspension the two rigid-body modes are kept with
zero frequency (the beam then drifts after the hit, as a truly free beam
would).

`ModalModel` gives the deflection and the section rotation of every mode at
any position, which is all the response synthesis needs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fullfield.analysis.fe import Beam, beam_from_spec, elements
from fullfield.sim.config import SimConfig

__all__ = ["ModalModel", "TrueStructure", "build_structure", "modal_model", "smooth_zone_modulus"]


@dataclass(frozen=True)
class TrueStructure:
    """The true beam and the properties of its elements.

    Attributes
    ----------
    beam : analysis.fe.Beam
        The fine true model (anomalies, accelerometer masses and pads included).
    element_centres : numpy.ndarray, shape (n_elements,)
        Centre of each element, m.
    element_E : numpy.ndarray, shape (n_elements,)
        Young's modulus of each element, Pa.
    element_height : numpy.ndarray, shape (n_elements,)
        Height of each element, m.
    """

    beam: Beam
    element_centres: np.ndarray
    element_E: np.ndarray
    element_height: np.ndarray


@dataclass(frozen=True, eq=False)
class ModalModel:
    """The modes that make up the true response.

    Attributes
    ----------
    beam : analysis.fe.Beam
        The model the shapes belong to.
    frequencies : numpy.ndarray, shape (n_modes,)
        Undamped natural frequencies, Hz (0 for a free rigid-body mode).
    damping : numpy.ndarray, shape (n_modes,)
        Modal damping ratios.
    kinds : tuple of str, length n_modes
        ``"rigid"``, ``"suspension"`` or ``"elastic"``.
    shapes : numpy.ndarray, shape (n_modes, n_dof)
        Mass-normalised DOF vectors (1/sqrt(kg) per unit of each DOF).
    """

    beam: Beam
    frequencies: np.ndarray
    damping: np.ndarray
    kinds: tuple[str, ...]
    shapes: np.ndarray

    @property
    def n_modes(self) -> int:
        """Number of modes (``frequencies.size``)."""
        return int(self.frequencies.size)

    @property
    def elastic(self) -> np.ndarray:
        """Boolean mask of the elastic modes, shape (n_modes,)."""
        return np.array([k == "elastic" for k in self.kinds])

    def deflection(self, x: np.ndarray) -> np.ndarray:
        """Deflection of every mode at positions `x` (m), shape (n_modes, n_x), m per unit q.

        Parameters
        ----------
        x : ndarray, shape (n_x,)
            Positions along the beam, m from its left end.

        Returns
        -------
        ndarray, shape (n_modes, n_x)
            Deflection, m per unit modal coordinate q.
        """
        return self.beam.deflection_at(self.shapes, np.asarray(x, dtype=float))

    def rotation(self, x: np.ndarray) -> np.ndarray:
        """Section rotation of every mode at positions `x` (m), shape (n_modes, n_x), rad per unit q.

        Uses the element's own rotation interpolation (the exact Timoshenko
        one; dw/dx of the Hermite cubics for Euler-Bernoulli).

        Parameters
        ----------
        x : float or ndarray, shape (n_x,)
            Positions along the beam, m from its left end (a scalar counts as n_x = 1;
            positions off the beam get the rotation at its nearest end).

        Returns
        -------
        ndarray, shape (n_modes, n_x)
            Section rotation, rad per unit modal coordinate q.
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        beam = self.beam
        le = beam.length / beam.n_elements
        e = np.clip(np.floor(x / le).astype(int), 0, beam.n_elements - 1)
        xi = np.clip(x / le - e, 0.0, 1.0)
        phi = elements.shear_parameter(beam.height, beam.element_length, beam.theory,
                                          beam.poisson, beam.shear_coefficient)
        n = elements.rotation_functions(xi, np.full(x.size, le), phi[e])     # (n_x, 4)
        dofs = beam.element_dofs[e]                                              # (n_x, 4)
        return np.einsum("xk,mxk->mx", n, self.shapes[:, dofs])


def _overlap_fraction(edges: np.ndarray, start: float, end: float) -> np.ndarray:
    """Fraction of each element [edges[i], edges[i+1]] inside [start, end], shape (n_elements,)."""
    lo = np.maximum(edges[:-1], start)
    hi = np.minimum(edges[1:], end)
    return np.clip(hi - lo, 0.0, None) / np.diff(edges)


def smooth_zone_modulus(x: np.ndarray, start: float, end: float, E0: float, E: float) -> np.ndarray:
    """The raised-cosine modulus of a smooth soft zone at positions `x`, Pa.

    Parameters
    ----------
    x : ndarray
        Positions along the beam, m.
    start, end : float
        Ends of the zone, m (``end > start``).
    E0 : float
        Modulus outside the zone and at its ends, Pa.
    E : float
        Modulus at the zone's centre, Pa.

    Returns
    -------
    ndarray
        ``E0 - (E0 - E) (1 - cos(2 pi (x - start) / (end - start))) / 2`` inside, `E0` outside.
    """
    x = np.asarray(x, dtype=float)
    theta = 2 * np.pi * (x - start) / (end - start)
    inside = (x >= start) & (x <= end)
    return np.where(inside, E0 - (E0 - E) * (1 - np.cos(theta)) / 2, E0)


def _smooth_zone_compliance(edges: np.ndarray, start: float, end: float, E0: float, E: float) -> np.ndarray:
    """Mean of ``1/E(x)`` over each element for a raised-cosine zone, exact, shape (n_elements,).

    With ``phi = 2 pi (x - start) / (end - start) - pi`` the modulus is ``a - b cos(phi)``,
    a = (E0 + E) / 2, b = (E0 - E) / 2, and ``int dphi / (a - b cos phi)`` is
    ``2 / sqrt(E0 E) * arctan2(sqrt(E0 / E) sin(phi / 2), cos(phi / 2))`` on [-pi, pi]
    (continuous there; the whole zone's mean compliance is ``1 / sqrt(E0 E)``).
    """
    span = end - start
    lo = np.clip(edges[:-1], start, end)
    hi = np.clip(edges[1:], start, end)

    def antiderivative(x):
        half = (2 * np.pi * (x - start) / span - np.pi) / 2
        return 2 / np.sqrt(E0 * E) * np.arctan2(np.sqrt(E0 / E) * np.sin(half), np.cos(half))

    inside = span / (2 * np.pi) * (antiderivative(hi) - antiderivative(lo))      # int 1/E over the part inside
    length = np.diff(edges)
    return ((length - (hi - lo)) / E0 + inside) / length


def build_structure(config: SimConfig) -> TrueStructure:
    """The true fine beam of the virtual lab.

    Parameters
    ----------
    config : SimConfig
        The ``sim:`` section.

    Returns
    -------
    TrueStructure
    """
    b = config.beam
    edges = np.linspace(0.0, b.length, b.n_elements + 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    height = np.full(b.n_elements, b.height)
    modulus = np.full(b.n_elements, b.E)
    notches = config.notches
    if notches:
        # Compliance-weighted mean: the element's bending flexibility is that of its parts
        # (the notches do not overlap, so the parts' fractions add up).
        fractions = [_overlap_fraction(edges, n.position - n.width / 2, n.position + n.width / 2)
                     for n in notches]
        compliance = (1 - sum(fractions[1:], fractions[0])) / b.height**3
        for n, f in zip(notches, fractions):
            compliance = compliance + f / (b.height - n.depth) ** 3
        height = compliance ** (-1.0 / 3.0)
    if config.soft_zone is not None:
        z = config.soft_zone
        if z.profile == "smooth":
            modulus = 1.0 / _smooth_zone_compliance(edges, z.start, z.end, b.E, z.E)
        else:
            f = _overlap_fraction(edges, z.start, z.end)
            modulus = 1.0 / ((1 - f) / b.E + f / z.E)
    beam = beam_from_spec(b, E=modulus, height=height)
    return TrueStructure(beam, centres, np.asarray(beam.E), np.asarray(beam.height))


def modal_model(structure: TrueStructure, config: SimConfig) -> ModalModel:
    """The modes below ``config.max_frequency`` (and the two rigid/suspension ones).

    Parameters
    ----------
    structure : TrueStructure
    config : SimConfig

    Returns
    -------
    ModalModel
    """
    beam = structure.beam
    n = 8
    while True:
        modes = beam.modes(n)
        if modes.frequencies[-1] > config.max_frequency or n >= 256:
            break
        n *= 2
    keep = modes.frequencies <= config.max_frequency
    freqs = modes.frequencies[keep]
    shapes = modes.shapes[keep]
    rigid = beam.rigid_body_modes().T                                  # (2, n_dof), mass-orthonormal
    if config.suspension is not None:
        freqs_s, rigid = _suspension_modes(beam, rigid, config)
        kinds = ["suspension"] * 2
        zeta = [config.suspension.damping] * 2
    else:
        freqs_s = np.zeros(2)
        kinds = ["rigid"] * 2
        zeta = [0.0, 0.0]
    freqs = np.concatenate([freqs_s, freqs])
    shapes = np.concatenate([rigid, shapes])
    kinds += ["elastic"] * (freqs.size - 2)
    zeta += config.damping_of(freqs.size - 2)
    return ModalModel(beam, np.asarray(freqs, float), np.asarray(zeta, float), tuple(kinds),
                      np.asarray(shapes, float))


def _suspension_modes(beam: Beam, rigid: np.ndarray, config: SimConfig) -> tuple[np.ndarray, np.ndarray]:
    """Bounce and rock modes of the beam on its pads, in the span of its rigid-body modes.

    The pads' stiffness projected on the rigid-body modes R gives the 2 x 2
    problem ``(R^T K_pads R) v = w**2 v`` (R is mass-orthonormal); its
    eigenvectors combine R into the suspension modes, still mass-orthonormal.

    Returns
    -------
    frequencies : numpy.ndarray, shape (2,)
        Hz, ascending.
    shapes : numpy.ndarray, shape (2, n_dof)
    """
    s = config.suspension
    at_pads = beam.deflection_at(rigid, np.asarray(s.positions, float))     # (2, n_pads)
    k_r = s.stiffness * at_pads @ at_pads.T
    w2, v = np.linalg.eigh(k_r)
    shapes = v.T @ rigid
    # Deterministic sign, as analysis.fe does: the largest deflection positive.
    w = shapes[:, 0::2]
    sign = np.sign(w[np.arange(2), np.argmax(np.abs(w), axis=1)])
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi), shapes * sign[:, None]
