"""When a hammer's force starts: the hit's onset in a DAQ record, to line it up with a camera.

The force is at its noise level before the hit. The onset is the last sample before the
force's first crossing of `ONSET_FRACTION` of its peak at which the force was still within its
noise (`NOISE_SIGMAS` of the lead-in's scatter): the start of the rise, found to a sample.
"""
from __future__ import annotations

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError

__all__ = ["NOISE_SIGMAS", "ONSET_FRACTION", "force_onset"]

#: The rise is followed back from this fraction of the peak force.
ONSET_FRACTION = 0.1
#: The force is within its noise below this many standard deviations of the lead-in.
NOISE_SIGMAS = 4.0


def force_onset(force: np.ndarray, lead_in: int = 64) -> int:
    """Index of the sample at which a hammer's force starts to rise.

    Parameters
    ----------
    force : ndarray, shape (n_samples,)
        The force, N (any sign convention: the larger excursion is the hit).
    lead_in : int
        Samples at the start known to be before the hit: their scatter is the noise level.

    Returns
    -------
    int
        The onset sample's index.

    Raises
    ------
    ArgumentError
        On a force that is not 1-D or shorter than twice `lead_in`.
    AnalysisError
        When the force never stands out of its noise (no hit), or already does in the lead-in.
    """
    f = np.asarray(force, dtype=float)
    if f.ndim != 1 or f.size < 2 * lead_in or lead_in < 8:
        raise ArgumentError(f"force_onset: needs a 1-D force of at least {2 * max(lead_in, 8)} samples and a "
                            f"lead-in of 8 or more, got shape {f.shape} and {lead_in}")
    f = f - np.median(f[:lead_in])
    if abs(f.min()) > abs(f.max()):
        f = -f
    noise = 1.4826 * float(np.median(np.abs(f[:lead_in])))
    peak = float(f.max())
    if not peak > 20.0 * max(noise, 1e-300):
        raise AnalysisError(f"no hit in the force: its peak {peak:.3g} is not 20 times its noise {noise:.3g}; "
                            "state --trigger-sample and --trigger-frame")
    crossing = int(np.argmax(f > ONSET_FRACTION * peak))
    if crossing < lead_in:
        raise AnalysisError(f"the force rises within its first {lead_in} samples: no quiet lead-in to find the hit's "
                            "onset from; state --trigger-sample and --trigger-frame")
    quiet = np.flatnonzero(f[:crossing] <= NOISE_SIGMAS * noise)
    return int(quiet[-1]) if quiet.size else crossing
