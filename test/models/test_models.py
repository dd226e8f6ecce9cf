"""FF-NN and DPM: physics layers against hand values, gradients, batching, safety, save/load."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import torch

from dpm_ros.models import (
    DeepPacejkaModel,
    ModelConfig,
    ModelFileError,
    VehicleConstants,
    build_model,
    load_model,
    save_model,
)
from dpm_ros.models.dpm import COEFFICIENTS
from dpm_ros.models.physics import bicycle, delta_c_alpha, pacejka, slip_angles
from dpm_ros.vehicle import load_vehicle_params

VEH = VehicleConstants(mass=2000.0, yaw_inertia=4000.0, lf=1.2, lr=1.6)


def history(n=8, seed=0, vx=8.0):
    g = torch.Generator().manual_seed(seed)
    h = torch.randn(n, 4, 5, generator=g, dtype=torch.float64) * torch.tensor([1.0, 0.3, 0.2, 0.1, 1.0],
                                                                              dtype=torch.float64)
    h[:, :, 0] += vx
    h[:, :, 4] += vx
    return h


def test_pacejka_layer_hand_values():
    # B=10, C=1.3, D=0.9, E=0.5, alpha=0.05, Fz=5000:
    # Bα = 0.5; atan(0.5) = 0.463648; inner = 0.5 − 0.5·(0.5 − 0.463648) = 0.481824
    # atan(inner) = 0.449001; sin(1.3·0.449001) = 0.551116; Fy = 5000·0.9·0.551116 = 2480.02 N
    fy = pacejka(torch.tensor(0.05), torch.tensor(10.0), torch.tensor(1.3), torch.tensor(0.9),
                 torch.tensor(0.5), 5000.0)
    ba = 0.5
    expected = 5000 * 0.9 * math.sin(1.3 * math.atan(ba - 0.5 * (ba - math.atan(ba))))
    assert float(fy) == pytest.approx(expected, rel=1e-6)
    assert float(fy) == pytest.approx(2480.02, abs=0.01)


def test_slip_angle_and_bicycle_hand_values():
    vx, vy, r, d = (torch.tensor(v, dtype=torch.float64) for v in (10.0, 0.5, 0.2, 0.1))
    a_f, a_r = slip_angles(vx, vy, r, d, 1.2, 1.6, 1.0)
    assert float(a_f) == pytest.approx(0.1 - math.atan((0.5 + 1.2 * 0.2) / 10.0))
    assert float(a_r) == pytest.approx(-math.atan((0.5 - 1.6 * 0.2) / 10.0))
    fx, fyf, fyr = (torch.tensor(v, dtype=torch.float64) for v in (500.0, 3000.0, 2500.0))
    xd = bicycle(vx, vy, r, d, fx, fyf, fyr, 2000.0, 4000.0, 1.2, 1.6)
    assert float(xd[0]) == pytest.approx((500 - 3000 * math.sin(0.1) + 2000 * 0.5 * 0.2) / 2000)
    assert float(xd[1]) == pytest.approx((2500 + 3000 * math.cos(0.1) - 2000 * 10 * 0.2) / 2000)
    assert float(xd[2]) == pytest.approx((3000 * math.cos(0.1) * 1.2 - 2500 * 1.6) / 4000)


def test_delta_c_alpha_eq10():
    c = torch.tensor([80000.0, 60000.0, 20000.0])
    np.testing.assert_allclose(delta_c_alpha(c, 60000.0).numpy(), [0.0, 0.0, 40000.0])


@pytest.mark.parametrize("guard", [True, False])
def test_gradients_reach_every_coefficient_and_weight(guard):
    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, physics_guard=guard)).double()
    h = history(64)
    h[:, 0, 3] = torch.linspace(-0.3, 0.3, 64, dtype=torch.float64)  # slip on both axles
    _, lat = m.forward_latent(h)
    coeffs = lat.coefficients
    coeffs.retain_grad()
    res, _ = m.physics(h, coeffs)
    res.pow(2).sum().backward()
    assert coeffs.grad is not None
    per_coeff = coeffs.grad.abs().sum(dim=0)
    assert torch.all(per_coeff > 0), dict(zip(COEFFICIENTS, per_coeff.tolist()))
    m.zero_grad()
    m(h).pow(2).sum().backward()
    for name, p in m.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name


@pytest.mark.parametrize("kind", ["ffnn", "dpm"])
def test_batch_of_one_equals_batch(kind):
    m = build_model(ModelConfig(kind=kind, vehicle=VEH)).double()
    h = history(16)
    full = m(h)
    for i in (0, 7, 15):
        torch.testing.assert_close(m(h[i:i + 1])[0], full[i])


@pytest.mark.parametrize("guard", [True, False])
def test_dpm_is_finite_at_standstill_and_with_wild_coefficients(guard):
    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, physics_guard=guard)).double()
    h = torch.zeros(4, 4, 5, dtype=torch.float64)
    h[1, 0, 1] = 3.0  # sideways at vx = 0
    h[2, 0, 3] = 0.5
    res, lat = m.forward_latent(h)
    assert torch.isfinite(res).all() and all(torch.isfinite(t).all() for t in lat)
    z = torch.full((4, 9), 1e4, dtype=torch.float64)
    coeffs = m.coefficients(z)
    res, lat = m.physics(history(4), coeffs)
    assert torch.isfinite(res).all() and torch.isfinite(lat.delta_c_alpha).all()


def test_guard_keeps_coefficients_in_range():
    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, physics_guard=True)).double()
    c = m.coefficients(torch.randn(1000, 9, dtype=torch.float64) * 50)
    b, d = c[:, [1, 5]], c[:, [3, 7]]
    assert b.min() >= 1.0 and b.max() <= 40.0 and d.min() >= 0.02 and d.max() <= 1.6


@pytest.mark.parametrize("guard", [True, False])
def test_coefficient_map_is_the_per_column_formula_in_float64(guard):
    """The broadcast map equals each coefficient's own range/centre formula, exactly in float64
    (its constants are kept in float64), and keeps z's batch-innermost layout."""
    from dpm_ros.models.dpm import CENTRE, RANGES, _logit_centre

    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, physics_guard=guard)).double()
    z = (torch.randn(9, 64, dtype=torch.float64) * 3).t()          # (64, 9) view, batch innermost
    got = m.coefficients(z)
    for i, name in enumerate(COEFFICIENTS):
        key = name if name == "Fx" else name[0]
        if guard:
            lo, hi = RANGES[key]
            want = lo + (hi - lo) * torch.sigmoid(z[:, i] + _logit_centre(key))
        else:
            want = CENTRE[key][0] + CENTRE[key][1] * z[:, i]
        if name == "Fx":
            want = want * (VEH.mass * VEH.gravity)
        assert torch.equal(got[:, i], want), name
    assert got.stride(0) == 1
    assert "coef_base" not in m.state_dict()          # derived constants are not saved


def test_flow_angles_are_the_steering_free_part_of_the_slip_angles():
    from dpm_ros.models.physics import flow_angles

    vx, vy, r, d = (torch.tensor(v) for v in ([8.0, 0.0, 3.0], [0.4, 0.1, -0.2], [0.3, 0.0, -0.5], [0.1, 0.2, -0.3]))
    flow_f, a_r = flow_angles(vx, vy, r, 1.2, 1.6, 1.0)
    a_f2, a_r2 = slip_angles(vx, vy, r, d, 1.2, 1.6, 1.0)
    assert torch.equal(d - flow_f, a_f2) and torch.equal(a_r, a_r2)


@pytest.mark.parametrize("kind", ["ffnn", "dpm"])
def test_save_load_same_outputs(tmp_path, kind):
    m = build_model(ModelConfig(kind=kind, vehicle=VEH, hidden=(32, 32, 32)))
    m.input_norm.mean.fill_(0.5)
    m.target_std.fill_(0.02)
    path = save_model(m, tmp_path / f"{kind}.pt", meta={"command": "test"})
    m2, meta = load_model(path)
    h = history(10).float()
    torch.testing.assert_close(m2(h), m.eval()(h), rtol=0, atol=0)
    assert meta["command"] == "test" and m2.config == m.config


def test_tampered_and_malicious_files_refused(tmp_path):
    m = build_model(ModelConfig(kind="dpm", vehicle=VEH, hidden=(16, 16, 16)))
    path = save_model(m, tmp_path / "dpm.pt")
    payload = torch.load(path, weights_only=True)
    payload["state_dict"]["trunk.out.bias"] += 1.0  # weights changed after saving
    torch.save(payload, tmp_path / "tampered.pt")
    with pytest.raises(ModelFileError, match="checksum"):
        load_model(tmp_path / "tampered.pt")

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    with open(tmp_path / "evil.pt", "wb") as fh:
        pickle.dump({"format": "dpm_ros.model", "x": Evil()}, fh)
    with pytest.raises(ModelFileError, match="not a safe"):
        load_model(tmp_path / "evil.pt")
    torch.save({"format": "something_else"}, tmp_path / "other.pt")
    with pytest.raises(ModelFileError, match="not a dpm_ros model"):
        load_model(tmp_path / "other.pt")
    (tmp_path / "trunc.pt").write_bytes(path.read_bytes()[:200])
    with pytest.raises(ModelFileError):
        load_model(tmp_path / "trunc.pt")
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "missing.pt")


def test_config_validation():
    with pytest.raises(ValueError, match="kind"):
        ModelConfig(kind="rnn", vehicle=VEH)
    with pytest.raises(ValueError, match="positive"):
        VehicleConstants(mass=-1.0, yaw_inertia=1.0, lf=1.0, lr=1.0)
    p = load_vehicle_params()
    v = VehicleConstants.from_vehicle_params(p)
    assert v.fz_front + v.fz_rear == pytest.approx(p.mass * 9.81)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_runs_on_cuda():
    m = build_model(ModelConfig(kind="dpm", vehicle=VEH)).cuda()
    out = m(history(32).float().cuda())
    assert out.device.type == "cuda" and torch.isfinite(out).all()


def test_substeps_integrate_the_bicycle_layer_and_latent_is_at_x_t():
    h = history(32)
    h[:, 0, 3] = torch.linspace(-0.2, 0.2, 32, dtype=torch.float64)
    one = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, substeps=1)).double()
    many = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, substeps=5)).double()
    many.load_state_dict(one.state_dict())
    res1, lat1 = one.forward_latent(h)
    res5, lat5 = many.forward_latent(h)
    torch.testing.assert_close(lat1.fy_front, lat5.fy_front)   # read-out at the state x_t either way
    # hand-rolled 5 Euler steps of the same physics with the same coefficients
    c = lat1.coefficients
    vx, vy, r = h[:, 0, 0], h[:, 0, 1], h[:, 0, 2]
    d = h[:, 0, 3]
    for _ in range(5):
        af, ar = slip_angles(vx, vy, r, d, VEH.lf, VEH.lr, 1.0)
        xd = bicycle(vx, vy, r, d, c[:, 0], pacejka(af, c[:, 1], c[:, 2], c[:, 3], c[:, 4], VEH.fz_front),
                     pacejka(ar, c[:, 5], c[:, 6], c[:, 7], c[:, 8], VEH.fz_rear), VEH.mass, VEH.yaw_inertia,
                     VEH.lf, VEH.lr)
        vx, vy, r = vx + 0.02 * xd[:, 0], vy + 0.02 * xd[:, 1], r + 0.02 * xd[:, 2]
    torch.testing.assert_close(res5, torch.stack((vx, vy, r), -1) - h[:, 0, :3])
    assert not torch.allclose(res1, res5)


def test_learned_steering_lag_is_a_first_order_actuator():
    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, steering="learned_lag")).double()
    h = history(8)
    h[:, 0, 3], h[:, 1, 3] = 0.2, 0.0
    with torch.no_grad():
        m.log_tau.fill_(math.log(0.05))
        # half a period (0.05 s) after a step from 0 to 0.2 with τ = 0.05 s: 0.2·(1 − e^−1)
        torch.testing.assert_close(m.steering_angle(h, 0, 0.5),
                                   torch.full((8,), 0.2 * (1 - math.exp(-1.0)), dtype=torch.float64))
        m.log_tau.fill_(math.log(1e-3))        # no lag: the paper's δ_t
        torch.testing.assert_close(m.steering_angle(h, 0, 0.5), h[:, 0, 3], atol=1e-12, rtol=0)
        m.log_tau.fill_(math.log(0.05))
    h[:, 0, 3] = torch.linspace(-0.2, 0.2, 8, dtype=torch.float64)
    m(h).pow(2).sum().backward()
    assert m.log_tau.grad is not None and m.log_tau.grad.abs() > 0
    with pytest.raises(ValueError, match="history"):
        ModelConfig(kind="dpm", vehicle=VEH, steering="learned_lag", history=1)
    with pytest.raises(ValueError, match="steering"):
        ModelConfig(kind="dpm", vehicle=VEH, steering="applied")
    with pytest.raises(ValueError, match="substeps"):
        ModelConfig(kind="dpm", vehicle=VEH, substeps=0)


def test_rate_limited_steering_slews_at_the_rate_limit_and_lags_small_steps():
    veh = VehicleConstants(mass=2000.0, yaw_inertia=4000.0, lf=1.2, lr=1.6, max_steer_rate=0.7)
    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=veh, steering="rate_limited", substeps=4)).double()
    assert float(m.steering_rate_limit().detach()) == pytest.approx(0.7)   # starts at the vehicle's rate
    h = torch.zeros(2, 4, 5, dtype=torch.float64)
    h[:, :, 0] = 8.0
    h[0, :3, 3] = 0.3       # a 0.3 rad step commanded two periods before t: slewing at 0.7 rad/s
    h[1, :3, 3] = 0.01      # a small step: below τ·ρ per sub-step, a pure first-order lag
    with torch.no_grad():
        d_t, means = m._actuator_at_t(h)
        assert float(d_t[0]) == pytest.approx(0.14, abs=1e-9)          # 2 periods × 0.07 rad
        assert [float(x) for x in (means[2][0], means[1][0], means[0][0])] == pytest.approx([0.0, 0.035, 0.105])
        tau = float(m.steering_time_constant().detach())
        assert float(d_t[1]) == pytest.approx(0.01 * (1 - math.exp(-0.2 / tau)), rel=1e-9)
        m.log_rate.fill_(math.log(20.0))                                 # no rate limit: only the lag
        assert float(m._actuator_at_t(h)[0][0]) == pytest.approx(0.3 * (1 - math.exp(-0.2 / tau)), rel=1e-9)
        m.log_rate.fill_(math.log(0.7))
    m(history(8)).pow(2).sum().backward()
    assert m.log_rate.grad.abs() > 0 and m.log_tau.grad.abs() > 0
    with torch.no_grad():               # the estimator's read-out sees the actuator's angle, not the command
        lat = m.latent(h)
        d_mid = 0.5 * (0.14 + 0.14 + min(0.7 * 0.025, (0.3 - 0.14) * (1 - math.exp(-0.025 / tau))))
        k_f, _ = slip_angles(h[:, 0, 0], h[:, 0, 1], h[:, 0, 2], torch.full((2,), d_mid, dtype=torch.float64),
                             veh.lf, veh.lr, 1.0)
        torch.testing.assert_close(lat.alpha_front[0], k_f[0])
    # a rollout carries the actuator angle: step 2 starts where step 1's actuator ended
    with torch.no_grad():
        w = h.clone()
        res1, carry = m.rollout_step(w, None)
        assert len(carry) == 3 and float(carry[2][0]) == pytest.approx(0.21, abs=1e-9)
        nxt = torch.roll(w, 1, dims=1)
        nxt[:, 0, :3] = w[:, 0, :3] + res1
        nxt[:, 0, 3:] = w[:, 0, 3:]
        _, carry2 = m.rollout_step(nxt, carry)
        d, tau, lim = 0.21, float(m.steering_time_constant()), 0.7 * 0.025   # by hand, 4 sub-steps
        for _ in range(4):
            d += max(-lim, min(lim, (0.3 - d) * (1 - math.exp(-0.025 / tau))))
        assert 0.27 < d < 0.28                  # slewing, then the lag near the command
        assert float(carry2[2][0]) == pytest.approx(d, abs=1e-9)


def test_relaxation_is_kinematic_in_steady_state_and_lags_a_step():
    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, relaxation=True, substeps=2)).double()
    steady = torch.zeros(3, 4, 5, dtype=torch.float64)
    steady[:, :, 0], steady[:, :, 1], steady[:, :, 2], steady[:, :, 3] = 8.0, 0.2, 0.1, 0.05
    a_f, a_r = m._transient_slip_at_t(steady)
    k_f, k_r = slip_angles(steady[:, 0, 0], steady[:, 0, 1], steady[:, 0, 2], steady[:, 0, 3], VEH.lf, VEH.lr, 1.0)
    torch.testing.assert_close(a_f, k_f)
    torch.testing.assert_close(a_r, k_r)
    step = steady.clone()
    step[:, 1:, 3] = 0.0                        # steering stepped 0 → 0.05 one period ago
    step[:, 1:, 1:3] = 0.0
    with torch.no_grad():
        m.log_sigma.fill_(math.log(4.0))       # long relaxation: the front slip has barely moved
        slow, _ = m._transient_slip_at_t(step)
        m.log_sigma.fill_(math.log(0.05))      # short: nearly the new kinematic slip
        fast, _ = m._transient_slip_at_t(step)
    assert torch.all(slow.abs() < fast.abs())
    m.log_sigma.data.fill_(math.log(0.5))
    m(history(8)).pow(2).sum().backward()
    assert m.log_sigma.grad is not None and torch.all(m.log_sigma.grad.abs() > 0)


def test_meta_with_non_json_values_still_loads_weights_only(tmp_path):
    m = build_model(ModelConfig(kind="ffnn", vehicle=VEH, hidden=(8, 8, 8)))
    path = save_model(m, tmp_path / "m.pt", meta={"torch": torch.__version__, "n": np.int64(3), "p": tmp_path})
    _, meta = load_model(path)
    assert meta == {"torch": str(torch.__version__), "n": "3", "p": str(tmp_path)}


@pytest.mark.parametrize("kw", [{}, {"substeps": 3, "steering": "learned_lag"}, {"relaxation": True, "substeps": 2}])
def test_latent_only_path_equals_the_forward_read_out(kw):
    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, **kw)).double()
    h = history(16)
    _, full = m.forward_latent(h)
    fast = m.latent(h)
    for a, b in zip(full, fast):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_custom_coefficient_ranges_bound_the_guard_and_are_saved(tmp_path):
    from dpm_ros.models import load_model, save_model

    ranges = {"Fx": [-1.5, 1.5], "B": [2.0, 20.0], "C": [1.0, 2.0], "D": [0.05, 1.4], "E": [-3.0, 0.5]}
    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, coefficient_ranges=ranges)).double()
    c = m.coefficients(torch.randn(2000, 9, dtype=torch.float64) * 50)
    for i, name in enumerate(COEFFICIENTS[1:], start=1):
        lo, hi = ranges[name[0]]
        assert lo <= c[:, i].min() and c[:, i].max() <= hi, name
    # z = 0 still maps to the centre, as with the default ranges
    c0 = m.coefficients(torch.zeros(1, 9, dtype=torch.float64))[0]
    torch.testing.assert_close(c0[1:5], torch.tensor([10.0, 1.3, 0.8, -0.5], dtype=torch.float64))
    save_model(m.float(), tmp_path / "m.pt")
    back, _ = load_model(tmp_path / "m.pt")
    assert back.config.coefficient_ranges == ranges
    assert DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH)).coefficient_ranges()["B"] == (1.0, 40.0)
    for bad in ({"B": [2, 20]}, {**ranges, "B": [11.0, 20.0]}, {**ranges, "C": [2.0, 1.0]},
                {**ranges, "D": [0.05, float("nan")]}, {**ranges, "E": "wide"}):
        with pytest.raises(ValueError, match="coefficient_ranges"):
            ModelConfig(kind="dpm", vehicle=VEH, coefficient_ranges=bad)


def test_friction_scaled_tires_follow_one_learned_curve_per_axle(tmp_path):
    """tire_model 'friction_scaled': per sample only μ̂ per axle; B from the stiffness law, C, E shared."""
    from dpm_ros.models import load_model, save_model

    m = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, tire_model="friction_scaled")).double()
    z = torch.randn(50, 9, dtype=torch.float64) * 2
    c = m.coefficients(z)
    free = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH)).double().coefficients(z)
    shape = m.tire_shape()
    torch.testing.assert_close(c[:, [0, 3, 7]], free[:, [0, 3, 7]])          # Fx and μ̂ = D as the guard maps them
    for axle, (ib, ic, idd, ie) in enumerate(((1, 2, 3, 4), (5, 6, 7, 8))):
        mu = c[:, idd]
        want_b = shape["K"][axle] * (1 - shape["s"][axle] * (1 - mu)) / (shape["C"][axle] * mu)
        torch.testing.assert_close(c[:, ib], want_b)
        assert torch.all(c[:, ic] == shape["C"][axle]) and torch.all(c[:, ie] == shape["E"][axle])
    # B·C·D at μ̂ = 1 is the learned dry stiffness K
    h = history(16)
    m(h).pow(2).sum().backward()
    for name in ("shape_c", "shape_e", "log_dry_stiffness", "stiffness_sensitivity"):
        g = getattr(m, name).grad
        assert g is not None and torch.isfinite(g).all() and g.abs().sum() > 0, name
    save_model(m.float(), tmp_path / "fs.pt")
    back, _ = load_model(tmp_path / "fs.pt")
    assert back.config.tire_model == "friction_scaled"
    with torch.no_grad():
        torch.testing.assert_close(back(h.float()), m.float()(h.float()))
    with pytest.raises(ValueError, match="tire_model"):
        ModelConfig(kind="dpm", vehicle=VEH, tire_model="magic")
