"""The sensing model (dpm_ros/vehicle/sensing.py): noise statistics, bias drift, latency, jitter,
drops and seeds as configured; presets load; bad input is a one-line error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpm_ros.vehicle.sensing import (
    CHANNELS,
    ChannelNoise,
    SensingConfig,
    SensingConfigError,
    SensingModel,
    load_presets,
    load_sensing,
)

N = 8000
DT_NS = 100_000_000


def stream(cfg: SensingConfig, seed: int = 0, n: int = N, state=(1.0, 2.0, 0.3, 10.0, 0.5, 0.2)):
    """(step of publication, measurement) for n steps of a constant state."""
    m = SensingModel(cfg, seed=seed)
    out = []
    for k in range(n):
        m.measure(k * DT_NS, *state)
        got = m.release()
        if got is not None:
            out.append((k, got))
    return m, out


def errors(out, channel: str, truth: float) -> np.ndarray:
    return np.array([getattr(msg, channel) - truth for _, msg in out])


def test_ideal_is_the_exact_state_at_once():
    _, out = stream(SensingConfig(), n=100)
    assert len(out) == 100 and all(k * DT_NS == msg.stamp_ns for k, msg in out)
    assert all(msg.vy == 0.5 and msg.r == 0.2 and msg.x == 1.0 for _, msg in out)
    assert not load_sensing("ideal").enabled


def test_white_noise_std_and_zero_mean_per_channel():
    cfg = SensingConfig("w", {ch: ChannelNoise(white_std=0.01 * (i + 1)) for i, ch in enumerate(CHANNELS)})
    _, out = stream(cfg)
    for i, (ch, truth) in enumerate(zip(CHANNELS, (1.0, 2.0, 0.3, 10.0, 0.5, 0.2))):
        e = errors(out, ch, truth)
        std = 0.01 * (i + 1)
        assert np.std(e) == pytest.approx(std, rel=4 / math.sqrt(2 * N)), ch     # 4 sigma of the std estimate
        assert abs(np.mean(e)) < 4 * std / math.sqrt(N), ch
        assert abs(np.corrcoef(e[:-1], e[1:])[0, 1]) < 4 / math.sqrt(N)          # white: no memory


def test_gauss_markov_bias_std_and_correlation_time():
    tau = 2.0
    cfg = SensingConfig("b", {"r": ChannelNoise(bias_std=0.01, bias_tau=tau)})
    _, out = stream(cfg, n=16000)
    e = errors(out, "r", 0.2)
    phi = math.exp(-0.1 / tau)
    assert np.corrcoef(e[:-1], e[1:])[0, 1] == pytest.approx(phi, abs=0.015)
    lag = 20                                                                     # 2 s = one τ
    assert np.corrcoef(e[:-lag], e[lag:])[0, 1] == pytest.approx(phi ** lag, abs=0.12)
    # 16000 samples / (2τ/dt = 40 per independent sample) = ~400 independent: std within ~15 %
    assert np.std(e) == pytest.approx(0.01, rel=0.15)


def test_drop_rate():
    _, out = stream(SensingConfig("d", drop_rate=0.05))
    assert 1 - len(out) / N == pytest.approx(0.05, abs=4 * math.sqrt(0.05 * 0.95 / N))


def test_fixed_latency_keeps_the_stamp_and_publishes_later():
    _, out = stream(SensingConfig("l", latency=0.2), n=50)
    assert [k for k, _ in out] == list(range(2, 50))
    assert all(k * DT_NS - msg.stamp_ns == 2 * DT_NS for k, msg in out)


def test_jitter_on_the_step_grid_and_in_order():
    """latency 0.1 + U(0, 0.1) s: nearest step 1 (u < 0.5) or 2; a message due with a newer one is
    superseded (k has 2 steps and k+1 has 1: probability 1/4); what is published is in stamp order."""
    m, out = stream(SensingConfig("j", latency=0.1, jitter=0.1))
    lags = np.array([(k * DT_NS - msg.stamp_ns) // DT_NS for k, msg in out])
    stamps = [msg.stamp_ns for _, msg in out]
    assert set(lags) == {1, 2} and all(a < b for a, b in zip(stamps, stamps[1:]))
    assert m.superseded / N == pytest.approx(0.25, abs=4 * math.sqrt(0.25 * 0.75 / N))
    assert np.mean(lags == 1) == pytest.approx(2 / 3, abs=0.03)          # P(1) = 0.5 of 0.75 published


STILL = type("O", (), {"x": 0, "y": 0, "yaw": 0, "vx": 1, "vy": 0, "r": 0})()


def test_seed_reproduces_and_differs():
    cfg = load_sensing("consumer_ins")
    _, a = stream(cfg, seed=3, n=300)
    _, b = stream(cfg, seed=3, n=300)
    _, c = stream(cfg, seed=4, n=300)
    assert a == b and a != c
    m = SensingModel(cfg, seed=3)
    first = [m.observe(k * DT_NS, STILL) for k in range(30)]
    m.reset()
    again = [m.observe(k * DT_NS, STILL) for k in range(30)]
    assert first == again


def test_yaw_is_wrapped():
    _, out = stream(SensingConfig("y", {"yaw": ChannelNoise(white_std=0.5)}), n=2000, state=(0, 0, math.pi - 0.01, 0, 0, 0))
    assert all(-math.pi <= msg.yaw <= math.pi for _, msg in out)


def test_presets_load_with_their_figures():
    p = load_presets()
    assert {"ideal", "rtk_ins", "consumer_ins", "wheel_imu_ekf"} <= set(p)
    assert p["rtk_ins"].channel("vy").white_std == pytest.approx(0.02)
    assert all(c.description for n, c in p.items() if n != "ideal")
    # ordered by quality: vy noise grows from RTK to the wheel/IMU EKF
    assert p["rtk_ins"].channel("vy").white_std < p["consumer_ins"].channel("vy").white_std \
        < p["wheel_imu_ekf"].channel("vy").white_std


@pytest.mark.parametrize("text, msg", [
    ("presets: {a: {vz: {white_std: 1}}}", "unknown key"),
    ("presets: {a: {vy: {white_std: -1}}}", "white_std must be"),
    ("presets: {a: {latency: 0.6}}", "must stay below"),
    ("presets: {a: {drop_rate: 1.0}}", "drop_rate"),
    ("presets: {a: {vy: {bias_std: 0.1, bias_tau: 0}}}", "bias_tau"),
    ("presets: [1, 2]", "mapping"),
])
def test_bad_files_are_one_line_errors(tmp_path, text, msg):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(SensingConfigError, match=msg) as e:
        load_sensing(f"{f}:a")
    assert "\n" not in str(e.value)


def test_unknown_preset_and_file_selection(tmp_path):
    with pytest.raises(SensingConfigError, match="unknown sensing preset 'nope'"):
        load_sensing("nope")
    f = tmp_path / "one.yaml"
    f.write_text("presets: {mine: {vy: {white_std: 0.1}}}")
    assert load_sensing(str(f)).name == "mine" and load_sensing(f"{f}:mine").channel("vy").white_std == 0.1
