"""When the update stops.

The iteration is semi-convergent (METHOD.md Sec. 7): with the step penalty it drifts towards
the unregularised fit of the noise if run for long, so it stops on a documented rule:

- ``"cost"`` (default): when the weighted cost falls by less than ``tolerance`` (relative) in
  one iteration, or rises; with a prior on the parameters themselves (``"smooth"``, ``"tv"``,
  ``prior``) the quantity watched is the objective, cost plus prior, which the iteration
  minimises (the cost alone stalls long before a total-variation profile has sharpened);
- ``"discrepancy"``: when the cost reaches ``discrepancy_factor`` times the cost expected from
  the noise alone (needs ``noise_std`` on every measured set);
- ``"iterations"``: after ``max_iterations``.

``max_iterations`` bounds all of them; the reason is recorded in ``UpdateResult.stop_reason``.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["STOP_RULES", "stop_reason"]

STOP_RULES = ("cost", "discrepancy", "iterations")


def stop_reason(rule: str, costs: Sequence[float], expected: float | None, tolerance: float,
                discrepancy_factor: float, objectives: Sequence[float] | None = None) -> str | None:
    """Why the update stops after its latest iteration, or None to go on.

    Parameters
    ----------
    rule : {"cost", "discrepancy", "iterations"}
        The stopping rule.
    costs : sequence of float
        Weighted cost at the start and after every iteration so far (at least two values).
    expected : float or None
        The cost the noise alone would give (used by ``"discrepancy"``).
    tolerance : float
        Relative cost decrease below which ``"cost"`` stops.
    discrepancy_factor : float
        ``"discrepancy"`` stops when the cost is at most this times `expected`.
    objectives : sequence of float, optional
        Cost plus the priors' value, as `costs`; when given, ``"cost"`` watches it instead.

    Returns
    -------
    str or None
        The reason, in words, or None.
    """
    watched, what = (costs, "cost") if objectives is None else (objectives, "objective")
    change = (watched[-2] - watched[-1]) / max(watched[-2], np.finfo(float).tiny)
    if rule == "cost" and change < tolerance:
        return (f"{what} rose by {-change:.2e} (relative)" if change < 0 else
                f"relative {what} decrease {change:.2e} < tolerance {tolerance:g}")
    if rule == "discrepancy":
        # The update refuses stop="discrepancy" unless every set has noise levels.
        assert expected is not None, "stop='discrepancy' needs the noise's expected cost"
        if costs[-1] <= discrepancy_factor * expected:
            return (f"cost {costs[-1]:.4g} reached {discrepancy_factor:g} x the noise's expected "
                    f"cost {expected:.4g}")
    return None
