"""The closed-form modal response against a numerical integration of the modal equations."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fullfield.sim.response import Pulse, hammer_force, modal_response

PULSES = (Pulse(0.001, 200.0, 2.5e-4), Pulse(0.004, 60.0, 3e-4))


def _integrate(f_hz: float, zeta: float, gain: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = 2 * np.pi * f_hz

    def rhs(tt, y):
        force = gain * hammer_force(PULSES, np.array([tt]))[0]
        return [y[1], force - 2 * zeta * w * y[1] - w * w * y[0]]

    sol = solve_ivp(rhs, (t[0], t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-11, atol=1e-18, max_step=2e-5,
                    method="DOP853")
    return sol.y[0], sol.y[1]


@pytest.mark.parametrize("f_hz, zeta", [(0.0, 0.0), (26.0, 0.1), (307.0, 0.005), (2680.0, 0.004)])
def test_closed_form_matches_integration(f_hz, zeta):
    t = np.linspace(0.0, 0.012, 1201)
    gain = 0.8
    q, qd, qdd = (modal_response([f_hz], [zeta], [gain], PULSES, t, d)[0] for d in range(3))
    ref_q, ref_qd = _integrate(f_hz, zeta, gain, t)
    assert np.max(np.abs(q - ref_q)) < 1e-7 * np.max(np.abs(ref_q))
    assert np.max(np.abs(qd - ref_qd)) < 1e-7 * np.max(np.abs(ref_qd))
    # The acceleration obeys the modal equation exactly.
    w = 2 * np.pi * f_hz
    ode = gain * hammer_force(PULSES, t) - 2 * zeta * w * qd - w * w * q
    assert np.max(np.abs(qdd - ode)) < 1e-9 * np.max(np.abs(qdd))


def test_response_is_zero_before_the_hit_and_continuous_at_pulse_end():
    p = Pulse(0.0, 1.0, 2e-4)
    t = np.array([-1e-3, -1e-9, p.width - 1e-12, p.width + 1e-12])
    q = modal_response([500.0], [0.01], [1.0], [p], t)[0]
    qd = modal_response([500.0], [0.01], [1.0], [p], t, 1)[0]
    assert q[0] == 0 and q[1] == 0
    assert abs(q[2] - q[3]) < 1e-6 * abs(q[3])  # it moves by q' dt ~ 2e-8 relative
    assert abs(qd[2] - qd[3]) < 1e-6 * abs(qd[3])


def test_free_mode_drifts_with_the_impulse():
    # After the pulse a free mode moves at the velocity impulse / 1 = 2 peak width / pi.
    p = Pulse(0.0, 100.0, 3e-4)
    t = np.array([0.01, 0.02])
    qd = modal_response([0.0], [0.0], [1.0], [p], t, 1)[0]
    assert np.allclose(qd, 2 * p.peak * p.width / np.pi, rtol=1e-12)


def test_bad_modal_data_is_refused():
    with pytest.raises(ValueError, match="damping"):
        modal_response([100.0], [1.2], [1.0], PULSES, np.zeros(3))
    with pytest.raises(ValueError, match="derivative"):
        modal_response([100.0], [0.1], [1.0], PULSES, np.zeros(3), 3)
