"""Model updating on small beams with known answers: recovery, Jacobians, sets, options."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.fe import Beam, PointMass
from fullfield.analysis.updating import MeasuredModes, UpdateOptions, UpdateResult, update

N = 40


def make_beam(E=180e9, height=0.015, theory="euler", point_masses=()):
    return Beam(length=0.5, n_elements=N, E=E, height=height, width=0.010, density=7400.0,
                theory=theory, point_masses=point_masses)


def measure(truth: Beam, positions, n_modes=4, label="camera", scale=1.0, **kw):
    modes = truth.modes(n_modes)
    shapes = scale * truth.deflection_at(modes, positions)
    return MeasuredModes(frequencies=modes.frequencies, shapes=shapes, positions=positions,
                         label=label, **kw)


def soft_truth():
    e = np.full(N, 180e9)
    e[24:28] = 120e9                 # off-centre: a midspan defect is not discriminating
    return make_beam(E=e)


def test_noiseless_per_element_moduli_are_recovered():
    truth = soft_truth()
    data = measure(truth, np.linspace(0, 0.5, 81), scale=-3.7)   # any scaling and sign
    # A light step penalty: without noise nothing needs damping (the paper's weight converges
    # too, only slowly).
    result = update(make_beam(), data, parameters="E", weighting="square",
                    regularisation=1e-4, max_iterations=40, stop="cost", tolerance=1e-6)
    assert isinstance(result, UpdateResult)
    np.testing.assert_allclose(result.parameters["E"], truth.E, rtol=0.02)
    assert result.history.cost[-1] < 1e-6 * result.history.cost[0]
    np.testing.assert_allclose(result.frequencies_used["camera"], truth.modes(4).frequencies,
                               rtol=1e-6)


def test_global_modulus_is_recovered_and_reported_in_pascal():
    truth = make_beam(E=190e9)
    data = measure(truth, np.linspace(0.01, 0.49, 30), n_modes=3)
    result = update(make_beam(), data, parameters="E_global", max_iterations=30,
                    tolerance=1e-12)
    assert result.parameters["E_global"].shape == (1,)
    assert result.parameters["E_global"][0] == pytest.approx(190e9, rel=1e-6)
    assert result.beam.E == pytest.approx(np.full(N, 190e9), rel=1e-6)
    assert 0 < result.std["E_global"][0] < 1e9


@pytest.mark.parametrize("sets", ["one", "two"])
def test_analytic_jacobian_matches_finite_differences(sets):
    # Heights and one global E of a Timoshenko beam with accelerometers, the real experiment's
    # parameterisation; the Jacobian of the residuals, checked through one step of each.
    pm = (PointMass(0.1, 0.004), PointMass(0.3, 0.004))
    rng = np.random.default_rng(3)
    truth = make_beam(E=185e9, height=0.015 * (1 + 0.03 * rng.standard_normal(N)),
                      theory="timoshenko", point_masses=pm)
    data = [measure(truth, np.linspace(0, 0.5, 25), n_modes=3)]
    if sets == "two":
        data.append(measure(truth, np.array([0.05, 0.1, 0.3, 0.45]), n_modes=3,
                            label="accelerometers", weighting="unitary", use_frequencies=False))
    model = make_beam(theory="timoshenko", point_masses=pm)
    kw = dict(parameters=("height", "E_global"), max_iterations=1, stop="iterations")
    an = update(model, data, sensitivities="analytic", **kw)
    fd = update(model, data, sensitivities="finite-difference", **kw)
    np.testing.assert_allclose(an.theta, fd.theta, rtol=0, atol=1e-5)
    assert an.theta.shape == (N + 1,)


def test_two_sets_with_their_own_weightings_combine():
    truth = soft_truth()
    camera = measure(truth, np.linspace(0, 0.5, 61), weighting="square")
    accel = measure(truth, np.array([0.05, 0.12, 0.2, 0.33, 0.41, 0.47]), label="accelerometers",
                    weighting="unitary", use_frequencies=False)
    result = update(make_beam(), [camera, accel], parameters="E", max_iterations=40,
                    regularisation=1e-4, tolerance=1e-6)
    labels = [r.label for r in result.residuals]
    assert labels == ["camera", "accelerometers"]
    assert len(result.residuals[1].eigenvalue) == 0           # eigenvalues counted once
    np.testing.assert_array_equal(result.residuals[1].shape_weights, 1.0)
    np.testing.assert_allclose(result.parameters["E"], truth.E, rtol=0.03)


def test_pairing_follows_mac_not_order():
    truth = soft_truth()
    modes = truth.modes(4)
    x = np.linspace(0, 0.5, 50)
    order = [2, 0, 3, 1]
    data = MeasuredModes(frequencies=modes.frequencies[order],
                         shapes=truth.deflection_at(modes, x)[order], positions=x)
    result = update(make_beam(), data, parameters="E", max_iterations=3, stop="iterations")
    np.testing.assert_array_equal(result.residuals[0].pairs, order)
    assert result.residuals[0].mac.min() > 0.99


def test_a_measured_mode_with_no_partner_is_named():
    x = np.linspace(0, 0.5, 50)
    rng = np.random.default_rng(0)
    data = MeasuredModes(frequencies=[300.0, 900.0], shapes=rng.standard_normal((2, 50)),
                         positions=x, label="camera")
    with pytest.raises(AnalysisError, match="camera mode 0 .*pairs with no numerical mode"):
        update(make_beam(), data)


def test_result_records_history_and_stop_reason():
    truth = soft_truth()
    data = measure(truth, np.linspace(0, 0.5, 61))
    result = update(make_beam(), data, parameters="E", max_iterations=5, stop="iterations")
    assert result.iterations == 5
    assert result.history.cost.shape == (6,)
    assert result.history.theta.shape == (6, N)
    assert result.history.regularisation.shape == (5,)
    assert np.all(np.diff(result.history.cost) < 0)
    assert "max_iterations" in result.stop_reason
    assert result.history.parameters(0, result)["E"] == pytest.approx(np.full(N, 180e9))
    hist = result.parameter_history["E"]
    assert hist.shape == (6, N)
    np.testing.assert_allclose(hist[-1], result.parameters["E"])
    assert np.all(result.std["E"] > 0)
    assert len(result.frequencies) == 7 and len(result.frequencies_unused) == 3
    stopped = update(make_beam(), data, parameters="E", max_iterations=200, tolerance=1e-2)
    assert "tolerance" in stopped.stop_reason and stopped.iterations < 200


def test_discrepancy_rule_stops_at_the_noise_level():
    truth = soft_truth()
    rng = np.random.default_rng(5)
    x = np.linspace(0, 0.5, 81)
    clean = measure(truth, x)
    sigma = 0.01 * np.abs(clean.shapes).max(axis=1)
    data = MeasuredModes(frequencies=clean.frequencies,
                         shapes=clean.shapes + sigma[:, None] * rng.standard_normal((4, 81)),
                         positions=x, noise_std=sigma)
    result = update(make_beam(), data, parameters="E", max_iterations=100, stop="discrepancy")
    assert "noise" in result.stop_reason
    final = result.residuals[0]
    assert result.history.cost[-1] <= final.expected_cost * 1.0 + 1e-12


@pytest.mark.parametrize("regularisation, kw", [
    ("gcv", {}), ("lcurve", {}), ("smooth", {"smoothness": 1.0}),
    ("tv", {"smoothness": 0.1, "tv_epsilon": 0.05}), (1e-3, {})])
def test_other_regularisations_run_and_improve_the_fit(regularisation, kw):
    truth = soft_truth()
    data = measure(truth, np.linspace(0, 0.5, 61))
    result = update(make_beam(), data, parameters="E", regularisation=regularisation,
                    max_iterations=8, stop="iterations", **kw)
    assert result.history.cost[-1] < 0.7 * result.history.cost[0]
    assert np.all(result.history.regularisation > 0)
    assert np.all(result.parameters["E"] > 0)


def test_global_normalisation_is_offered():
    truth = soft_truth()
    data = measure(truth, np.linspace(0, 0.5, 61))
    rel = update(make_beam(), data, parameters="E", max_iterations=1, stop="iterations")
    glo = update(make_beam(), data, parameters="E", normalisation="global", max_iterations=1,
                 stop="iterations")
    z = glo.residuals[0]
    norm = np.sqrt(np.sum((z.msf[:, None] * data.shapes) ** 2))
    np.testing.assert_allclose(z.shape_scale, norm)
    assert not np.allclose(rel.theta, glo.theta)


def test_parameters_stay_physical():
    truth = soft_truth()
    rng = np.random.default_rng(1)
    x = np.linspace(0, 0.5, 81)
    clean = measure(truth, x)
    noisy = MeasuredModes(frequencies=clean.frequencies,
                          shapes=clean.shapes * (1 + 0.3 * rng.standard_normal((4, 81))),
                          positions=x)
    result = update(make_beam(), noisy, parameters="E", weighting="unitary",
                    max_iterations=15, stop="iterations")
    assert np.all(result.history.theta > 0)


@pytest.mark.parametrize("kwargs, words", [
    (dict(parameters="density"), "parameters"),
    (dict(weighting="cubic"), "weighting"),
    (dict(weighting="given"), "no weights"),
    (dict(normalisation="local"), "normalisation"),
    (dict(regularisation="ridge"), "regularisation"),
    (dict(regularisation=-1.0), "positive"),
    (dict(stop="never"), "stop"),
    (dict(stop="discrepancy"), "noise_std"),
    (dict(sensitivities="adjoint"), "sensitivities"),
    (dict(max_iterations=-1), "max_iterations"),
])
def test_bad_options_are_refused(kwargs, words):
    data = measure(soft_truth(), np.linspace(0, 0.5, 30), n_modes=2)
    # An argument error is also a ValueError, as users of numerical libraries expect.
    with pytest.raises(ValueError, match=words) as caught:
        update(make_beam(), data, **kwargs)
    assert isinstance(caught.value, ArgumentError)


def test_options_object_and_keywords_combine():
    data = measure(soft_truth(), np.linspace(0, 0.5, 30), n_modes=2)
    options = UpdateOptions(parameters="E", max_iterations=2, stop="iterations")
    by_object = update(make_beam(), data, options)
    by_keywords = update(make_beam(), data, parameters="E", max_iterations=2, stop="iterations")
    np.testing.assert_array_equal(by_object.history.theta, by_keywords.history.theta)
    assert update(make_beam(), data, options, max_iterations=1).iterations == 1
    with pytest.raises(ArgumentError, match=r"unknown option\(s\) max_iter \(did you mean max_iterations\?\)"):
        update(make_beam(), data, max_iter=3)
    with pytest.raises(ArgumentError, match="UpdateOptions"):
        update(make_beam(), data, {"parameters": "E"})


def test_bad_measured_sets_are_refused():
    x = np.linspace(0, 0.5, 10)
    with pytest.raises(ArgumentError, match="shape"):
        MeasuredModes(frequencies=[1.0, 2.0], shapes=np.ones((3, 10)), positions=x)
    with pytest.raises(ArgumentError, match="NaN"):
        MeasuredModes(frequencies=[1.0], shapes=np.full((1, 10), np.nan), positions=x)
    with pytest.raises(ArgumentError, match="positive"):
        MeasuredModes(frequencies=[-1.0], shapes=np.ones((1, 10)), positions=x)
    data = MeasuredModes(frequencies=[300.0], shapes=np.ones((1, 10)), positions=x + 0.2)
    with pytest.raises(ArgumentError, match="outside the beam"):
        update(make_beam(), data)
    a = measure(soft_truth(), x, n_modes=2)
    with pytest.raises(ArgumentError, match="distinct labels"):
        update(make_beam(), [a, a])


def test_noise_estimate_and_inverse_variance_weights():
    truth = soft_truth()
    rng = np.random.default_rng(11)
    x = np.linspace(0, 0.5, 400)
    clean = measure(truth, x)
    sigma = np.array([0.01, 0.02, 0.03, 0.05]) * np.abs(clean.shapes).max(axis=1)
    data = MeasuredModes(frequencies=clean.frequencies,
                         shapes=clean.shapes + sigma[:, None] * rng.standard_normal((4, 400)),
                         positions=x)
    np.testing.assert_allclose(data.estimated_noise(), sigma, rtol=0.15)
    weighted = data.noise_weights()
    assert weighted.weighting == "given"
    result = update(make_beam(), weighted, parameters="E", max_iterations=0, stop="iterations")
    r = result.residuals[0]
    model = make_beam().deflection_at(make_beam().modes(7), x)[r.pairs]
    expected = np.sum(weighted.weights * (model / r.msf[:, None] - data.shapes) ** 2)
    assert np.sum(r.shape_weights * r.shape**2) == pytest.approx(expected, rel=1e-10)
    with pytest.raises(AnalysisError, match="too few"):
        MeasuredModes(frequencies=[1.0], shapes=np.ones((1, 5)), positions=x[:5]).estimated_noise()


def test_window_averaged_sensitivities_match_finite_differences():
    # Camera values that average the deflection over a subset's length: the analytic Jacobian
    # of the window-averaged model holds against forward differences of the same residuals.
    rng = np.random.default_rng(5)
    truth = make_beam(E=185e9, height=0.015 * (1 + 0.03 * rng.standard_normal(N)), theory="timoshenko")
    data = measure(truth, np.linspace(0.02, 0.48, 25), n_modes=3, window=0.03)
    kw = dict(parameters=("height", "E_global"), max_iterations=1, stop="iterations")
    an = update(make_beam(theory="timoshenko"), data, sensitivities="analytic", **kw)
    fd = update(make_beam(theory="timoshenko"), data, sensitivities="finite-difference", **kw)
    np.testing.assert_allclose(an.theta, fd.theta, rtol=0, atol=1e-5)


def test_modelling_the_window_removes_the_smoothing_bias():
    # Shapes of the true beam averaged over 30 mm windows (as a long DIC subset sees them):
    # read as point values they give meaningless moduli; with the window modelled, the
    # noiseless data give the moduli back.
    from fullfield.analysis.updating.residuals import WINDOW_SAMPLES

    truth = soft_truth()
    modes = truth.modes(4)
    x = np.linspace(0.03, 0.47, 81)
    offsets = 0.03 * (np.arange(WINDOW_SAMPLES) + 0.5) / WINDOW_SAMPLES - 0.015
    averaged = np.stack([truth.deflection_at(modes, x + o) for o in offsets]).mean(axis=0)
    kw = dict(parameters="E", regularisation=1e-4, max_iterations=100, stop="cost", tolerance=1e-9)
    as_points = update(make_beam(), MeasuredModes(modes.frequencies, averaged, x), **kw)
    windowed = update(make_beam(), MeasuredModes(modes.frequencies, averaged, x, window=0.03), **kw)
    err_points = np.max(np.abs(as_points.beam.E / truth.E - 1))
    err_window = np.max(np.abs(windowed.beam.E / truth.E - 1))
    assert err_window < 0.02 and err_points > 0.5


def test_prior_holds_per_element_parameters_but_not_the_global_modulus():
    # Frequencies of a uniformly stiffer beam: with a strong prior on the heights, the global E
    # takes the whole change and the heights stay at their nominal value.
    truth = make_beam(E=190e9)
    data = measure(truth, np.linspace(0.02, 0.48, 25), n_modes=3, eigenvalue_weight=10.0)
    result = update(make_beam(), data, parameters=("height", "E_global"), prior=100.0,
                    regularisation=1e-3, max_iterations=30, tolerance=1e-9)
    assert result.parameters["E_global"][0] == pytest.approx(190e9, rel=2e-3)
    np.testing.assert_allclose(result.parameters["height"], 0.015, rtol=2e-3)
    with pytest.raises(ArgumentError, match="prior weight must be >= 0"):
        update(make_beam(), data, parameters="height", prior=-1.0, max_iterations=1)
    with pytest.raises(ArgumentError, match="window must be >= 0"):
        measure(truth, np.linspace(0.02, 0.48, 5), window=-0.01)


def test_the_nominal_prior_weighs_the_same_at_every_iteration():
    # The prior c * prior * sum (theta_e - 1)^2 has the curvature prior * I on the per-element
    # parameters, whatever the iteration: its matrix must not build up step after step.
    from fullfield.analysis.updating.layout import ParameterLayout
    from fullfield.analysis.updating.regularisation import Penalty

    layout = ParameterLayout(make_beam(), ("height", "E_global"))
    penalty = Penalty(layout, "paper", smoothness=0.02, tv_epsilon=0.01, step_damping=0.2, prior=3.0)
    theta = np.full(layout.size, 1.1)
    first, grad = penalty.terms(theta, 2.0)
    second, _ = penalty.terms(theta, 2.0)
    np.testing.assert_array_equal(first, second)
    np.testing.assert_allclose(np.diag(first)[:-1], 4.0)      # I + 3 I on the heights
    assert first[-1, -1] == 1.0                                # the global E is exempt
    np.testing.assert_allclose(grad[:-1], 2.0 * 3.0 * 0.1)


def test_noise_weights_keep_the_sets_other_choices():
    x = np.linspace(0, 0.5, 60)
    clean = measure(soft_truth(), x, n_modes=2)
    noisy = clean.shapes + 1e-3 * np.random.default_rng(5).standard_normal(clean.shapes.shape)
    data = MeasuredModes(frequencies=clean.frequencies, shapes=noisy, positions=x, label="camera",
                         eigenvalue_weight=3.0, window=0.01, use_frequencies=False)
    weighted = data.noise_weights()
    assert (weighted.eigenvalue_weight, weighted.window, weighted.use_frequencies, weighted.label) == \
        (3.0, 0.01, False, "camera")


def test_rigid_free_shapes_ignore_rigid_motion_leaking_into_the_measurement():
    # A suspension ringing through the record adds a straight line a + b x to every measured
    # shape. Compared orthogonally to rigid-body motion, the update does not see it at all.
    x = np.linspace(0, 0.5, 81)
    clean = measure(soft_truth(), x)
    line = np.outer([0.4, -0.3, 0.2, 0.5], np.ones_like(x)) + np.outer([0.8, 0.5, -1.0, 0.3], x - 0.2)
    leaky = np.abs(clean.shapes).max(axis=1, keepdims=True) * line + clean.shapes
    kw = dict(parameters="E", regularisation=1e-4, max_iterations=40, tolerance=1e-6)
    sets = [MeasuredModes(clean.frequencies, s, x, rigid_free=True) for s in (clean.shapes, leaky)]
    a, b = (update(make_beam(), s, **kw) for s in sets)
    np.testing.assert_allclose(a.parameters["E"], b.parameters["E"], rtol=1e-9)
    np.testing.assert_allclose(a.parameters["E"], soft_truth().E, rtol=0.02)
    # Without it the leaky shapes do not even pair with the model's, and a tenth of the leak
    # biases the moduli.
    with pytest.raises(AnalysisError, match="pairs with no numerical mode"):
        update(make_beam(), MeasuredModes(clean.frequencies, leaky, x), **kw)
    small = clean.shapes + 0.1 * (leaky - clean.shapes)
    plain = update(make_beam(), MeasuredModes(clean.frequencies, small, x), **kw)
    assert np.max(np.abs(plain.parameters["E"] / soft_truth().E - 1)) > 0.05
    with pytest.raises(ArgumentError, match="at least 6 locations"):
        MeasuredModes(clean.frequencies[:1], clean.shapes[:1, :2], x[:2], rigid_free=True)


def test_rigid_free_jacobian_matches_finite_differences():
    from fullfield.analysis.updating.evaluation import Evaluator
    from fullfield.analysis.updating.layout import ParameterLayout

    x = np.linspace(0, 0.5, 41)
    data = MeasuredModes(*(lambda m: (m.frequencies, m.shapes, x))(measure(soft_truth(), x, n_modes=3)),
                         rigid_free=True, window=0.01)
    layout = ParameterLayout(make_beam(), ("height", "E_global"))
    evaluator = Evaluator(layout, [data], "square", "relative", 0.8, 6)
    theta = np.linspace(0.95, 1.05, layout.size)
    ev = evaluator.evaluate(theta)
    np.testing.assert_allclose(evaluator.jacobian(theta, ev), evaluator.fd_jacobian(theta, ev, step=1e-7),
                               rtol=2e-4, atol=2e-4 * np.abs(evaluator.jacobian(theta, ev)).max())


def test_the_anomaly_support_is_where_the_profile_drops_significantly():
    from fullfield.analysis.updating import anomaly_support

    rng = np.random.default_rng(4)
    x = np.linspace(0.0, 0.5, 1000)
    h = 0.015 + 1e-5 * rng.standard_normal(1000)
    h[600:640] -= 0.002                      # a dip 20 mm wide
    h[200:205] -= 0.0003                     # a small one, below 0.3 of the deepest
    support = anomaly_support(x, h, pad=0.005)
    assert support[600:640].all() and support.sum() < 40 + 2 * 11
    assert not support[190:215].any()
    assert not anomaly_support(x, np.full(1000, 0.015)).any()     # nothing stands out
    flat_noise = 0.015 + 1e-5 * rng.standard_normal(1000)
    assert not anomaly_support(x, flat_noise).any()               # noise alone: nothing 4 std deep
    with pytest.raises(ArgumentError, match="fraction"):
        anomaly_support(x, h, fraction=0.0)


def test_per_element_prior_weights_hold_only_the_weighted_elements():
    # Heights held near nominal everywhere but in elements 24-27: the soft zone's effect on
    # the modes can only go there (as a height change, the parameter updated).
    x = np.linspace(0, 0.5, 81)
    data = measure(soft_truth(), x)
    weights = np.full(N, 1e3)
    weights[24:28] = 0.0
    r = update(make_beam(), data, parameters="height", prior=weights, max_iterations=60, tolerance=1e-8)
    theta = r.parameters["height"] / 0.015
    assert np.max(np.abs(np.delete(theta, range(24, 28)) - 1)) < 2e-3
    # The zone stiffens or softens element by element, but as a whole it is softer (its
    # bending compliance, the mean of 1 / h^3, grows).
    assert 1.0 / np.mean(theta[24:28] ** -3.0) < 0.85
    with pytest.raises(ArgumentError, match="40 elements"):
        update(make_beam(), data, parameters="height", prior=np.zeros(10), max_iterations=1)


def test_nominal_section_scale_undoes_the_modulus_height_trade_off():
    from fullfield.analysis.fe import Beam
    from fullfield.analysis.updating import nominal_section_scale
    nominal = Beam(length=0.5, n_elements=100, height=0.010, width=0.015, E=2.0e11, density=7850.0,
                   theory="euler")
    lifted = nominal.with_parameters(height=0.0102 * np.ones(100), E=2.0e11 / 1.02 ** 2)
    # The bending modes see E h^2: the lifted beam with the lowered modulus rings alike; with
    # shear (Timoshenko, h/L = 1/50) they differ by the shear's share of the change, 3e-4 at mode 3.
    np.testing.assert_allclose(lifted.modes(3).frequencies, nominal.modes(3).frequencies, rtol=1e-9)
    thick = [b.with_parameters(theory="timoshenko").modes(3).frequencies for b in (nominal, lifted)]
    np.testing.assert_allclose(thick[1], thick[0], rtol=5e-4)
    k = nominal_section_scale(lifted.height, 0.010)
    assert k == pytest.approx(1.02)
    x = 0.005 * (np.arange(100) + 0.5)
    notched = np.where(np.abs(x - 0.3) < 0.01, 0.007, 0.0102)
    assert nominal_section_scale(notched, 0.010, inside=(x > 0.025) & (x < 0.475)) == pytest.approx(1.02)
    with pytest.raises(ArgumentError, match="nominal height"):
        nominal_section_scale(notched, 0.0)
    with pytest.raises(ArgumentError, match="selects no element"):
        nominal_section_scale(notched, 0.010, inside=np.zeros(100, bool))


def test_held_median_keeps_the_nominal_section_and_gives_the_modulus():
    # A healthy beam measured exactly; the model starts from the wrong modulus. Heights and E
    # trade (E h^2): the held median keeps the heights at nominal and lets E take the change.
    truth = make_beam(E=190e9, point_masses=(PointMass(0.1, 0.004), PointMass(0.3, 0.004)))
    data = measure(truth, np.linspace(0.01, 0.49, 40), n_modes=3, weighting="square")
    model = make_beam(point_masses=(PointMass(0.1, 0.004), PointMass(0.3, 0.004)))
    inside = np.ones(N, bool)
    held = update(model, data, parameters=("height", "E_global"), regularisation="tv", max_iterations=30,
                  hold_median=inside)
    assert np.median(held.parameters["height"]) == pytest.approx(0.015, rel=1e-12)
    assert held.parameters["E_global"][0] == pytest.approx(190e9, rel=2e-3)
    np.testing.assert_allclose(held.frequencies_used["camera"], truth.modes(3).frequencies, rtol=1e-3)
    with pytest.raises(ArgumentError, match="needs parameters 'height' and 'E_global'"):
        update(model, data, parameters="height", hold_median=inside)
    with pytest.raises(ArgumentError, match="boolean mask"):
        update(model, data, parameters=("height", "E_global"), hold_median=np.zeros(N, bool))
    with pytest.raises(ArgumentError, match="3 entries for a model of 40"):
        update(model, data, parameters=("height", "E_global"), hold_median=np.ones(3, bool))
