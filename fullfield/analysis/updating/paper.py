"""The paper's numerical experiment (Sec. 3): reference beam and noisy modal datasets A and B.

The paper's Fig. 3 (beam dimensions) is not in its text; this module uses a 500 mm long beam of
rectangular section that bends over its 10 mm height (15 mm wide), `PAPER_BEAM`. Everything
else is the paper's: 999 Euler-Bernoulli elements, free-free, density 7400 kg/m^3, E = 180 GPa with elements 500-520
(counted from 0, inclusive) at 36 GPa, the first 5 elastic modes, dataset A at 6 points with
shape SNRs 70/67/64/61/58 dB and dataset B at 1000 points (every node) with 30/27/24/21/18 dB
(Table 1); noise zero-mean Gaussian with ``SNR_dB = 20 log10(S_rms / N_rms)`` per shape.
"""
from __future__ import annotations

import numpy as np

from fullfield.analysis.fe import Beam, BeamSpec, beam_from_spec
from fullfield.analysis.updating.residuals import MeasuredModes

__all__ = ["N_ELEMENTS", "PAPER_BEAM", "SNR_A", "SNR_B", "SOFT_ZONE", "dataset", "dataset_a", "dataset_b", "initial_beam", "reference_beam", "zone_errors"]

E_NOMINAL, E_SOFT = 180e9, 36e9
N_ELEMENTS = 999
#: The paper's numerical beam, bending over its 10 mm height.
PAPER_BEAM = BeamSpec(length=0.5, height=0.010, width=0.015, E=E_NOMINAL, density=7400.0,
                      n_elements=N_ELEMENTS, theory="euler")
LENGTH = PAPER_BEAM.length
SOFT_ZONE = slice(500, 521)
SNR_A = (70.0, 67.0, 64.0, 61.0, 58.0)
SNR_B = (30.0, 27.0, 24.0, 21.0, 18.0)


def reference_beam(n_elements: int = N_ELEMENTS) -> Beam:
    """The true beam: uniform, with the soft zone (scaled to the mesh if not 999 elements).

    Parameters
    ----------
    n_elements : int
        Number of equal elements (999 in the paper); the soft zone keeps its place along the
        beam, rounded to this mesh's elements.

    Returns
    -------
    Beam
    """
    e = np.full(n_elements, E_NOMINAL)
    lo = int(round(SOFT_ZONE.start * n_elements / N_ELEMENTS))
    hi = int(round(SOFT_ZONE.stop * n_elements / N_ELEMENTS))
    e[lo:hi] = E_SOFT
    return beam_from_spec(PAPER_BEAM, n_elements=n_elements, E=e)


def initial_beam(n_elements: int = N_ELEMENTS) -> Beam:
    """The model to update: the same beam with a uniform 180 GPa.

    Parameters
    ----------
    n_elements : int
        Number of equal elements (999 in the paper).

    Returns
    -------
    Beam
    """
    return beam_from_spec(PAPER_BEAM, n_elements=n_elements)


def dataset(positions: np.ndarray, snr_db, rng: np.random.Generator, label: str,
            truth: Beam | None = None, n_modes: int = 5) -> MeasuredModes:
    """Noisy modal data of the true beam at positions.

    Parameters
    ----------
    positions : ndarray, shape (n_locations,)
        m.
    snr_db : sequence of float, length n_modes
        Shape SNR of each mode, dB.
    rng : numpy.random.Generator
        Source of the Gaussian shape noise.
    label : str
        Name of the set (``MeasuredModes.label``).
    truth : Beam, optional
        Default :func:`reference_beam`.
    n_modes : int
        Number of elastic modes, the lowest; ``snr_db`` has one value per mode.

    Returns
    -------
    MeasuredModes
        Exact frequencies, noisy shapes, with ``noise_std`` set to the noise added.
    """
    truth = truth or reference_beam()
    modes = truth.modes(n_modes)
    clean = truth.deflection_at(modes, positions)
    s_rms = np.sqrt(np.mean(clean**2, axis=1))
    n_rms = s_rms / 10.0 ** (np.asarray(snr_db, dtype=float) / 20.0)
    noisy = clean + n_rms[:, None] * rng.standard_normal(clean.shape)
    return MeasuredModes(frequencies=modes.frequencies, shapes=noisy, positions=positions,
                         label=label, noise_std=n_rms)


def dataset_b(rng: np.random.Generator, truth: Beam | None = None) -> MeasuredModes:
    """Dataset B: 1000 points (the nodes of the 999-element mesh), Table 1's camera SNRs.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the shape noise.
    truth : Beam, optional
        The true beam; default :func:`reference_beam`.

    Returns
    -------
    MeasuredModes
        The 5 lowest elastic modes at 1000 evenly spaced positions over the length: exact
        frequencies, shapes with noise at ``SNR_B``, labelled ``"B (1000 points)"``.
    """
    return dataset(np.linspace(0.0, LENGTH, 1000), SNR_B, rng, "B (1000 points)", truth)


def dataset_a(rng: np.random.Generator, truth: Beam | None = None) -> MeasuredModes:
    """Dataset A: 6 randomly placed points (on nodes), Table 1's accelerometer SNRs.

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws the 6 nodes (of the 999-element mesh's 1000), then the shape noise.
    truth : Beam, optional
        The true beam; default :func:`reference_beam`.

    Returns
    -------
    MeasuredModes
        The 5 lowest elastic modes at the 6 nodes' positions (m, increasing): exact
        frequencies, shapes with noise at ``SNR_A``, labelled ``"A (6 points)"``.
    """
    nodes = np.sort(rng.choice(1000, size=6, replace=False))
    return dataset(nodes * LENGTH / 999, SNR_A, rng, "A (6 points)", truth)


def zone_errors(E: np.ndarray, truth: Beam | None = None) -> dict[str, float]:
    """Mean relative modulus error inside and outside the soft zone, and the zone's centre.

    Parameters
    ----------
    E : ndarray, shape (n_elements,)
        Updated moduli, Pa.
    truth : Beam, optional
        The true beam, whose elements below 180 GPa are the soft zone; default
        :func:`reference_beam` on ``len(E)`` elements.

    Returns
    -------
    dict
        ``inside``, ``outside`` (mean |E - E_true| / E_true), ``centre`` (element of the
        minimum of the moduli smoothed over the zone's width), ``min_E``, ``max_E``.
    """
    truth = truth or reference_beam(len(E))
    rel = np.abs(E - truth.E) / truth.E
    inside = np.zeros(len(E), dtype=bool)
    inside[truth.E < E_NOMINAL] = True
    width = int(inside.sum())
    smooth = np.convolve(E, np.ones(width) / width, mode="same")
    return {"inside": float(rel[inside].mean()), "outside": float(rel[~inside].mean()),
            "centre": int(np.argmin(smooth)), "min_E": float(E.min()), "max_E": float(E.max())}
