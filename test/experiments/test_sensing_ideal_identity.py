"""DPM-R with ideal sensing and the noise floor off drives exactly as Table I's DPM-R (issue [L]: the
remedies must not change the shipped results)."""

from __future__ import annotations

import numpy as np
import pytest


def _drive(sensing, floor: float | None, paper_law: bool = False):
    from dpm_ros.experiments.closed_loop import run_closed_loop
    from dpm_ros.experiments.control_experiments import controller_params
    from dpm_ros.models.defaults import resolve_model
    from dpm_ros.models.latent_estimator import LatentEstimator, configured_threshold
    from dpm_ros.mppi.settings import build_controller, load_controller_settings
    from dpm_ros.track import load_track

    track = load_track("circle", mu=0.4)
    over = {**controller_params("dpmr"), "track": "circle", "samples": 32, "compile": False}
    if floor is not None:
        over["risk_floor"] = floor
    v = load_controller_settings(overrides=over)
    dpm = resolve_model("dpm")[0]
    est = LatentEstimator(dpm, configured_threshold("dpm", dpm))
    ctl = build_controller(v, track, model=dpm)
    if paper_law:                                   # the law as the paper writes it, with no floor at all
        from dpm_ros.mppi.risk import RiskSpeedLaw

        ctl.risk = RiskSpeedLaw(v_max=float(v["v_ref"]), v_min=float(v["risk_v_min"]), w1=float(v["risk_w1"]),
                                w2=float(v["risk_w2"]), w3=float(v["risk_w3"]))
    res = run_closed_loop(track, ctl, est, laps=1, max_time=4.0, sensing=sensing)
    return res.extra["v_ref"], res.extra["delta_c_alpha"], np.asarray(res.log.rows)


@pytest.mark.long                   # three 4-s DPM-R drives: about 2 min on a loaded 2-core machine
@pytest.mark.usefixtures("one_torch_thread")
def test_ideal_sensing_and_no_floor_is_table_one_bit_for_bit():
    from dpm_ros.vehicle.sensing import SensingModel, load_sensing

    v_plain, d_plain, log_plain = _drive(None, None, paper_law=True)  # Table I: no sensing model, the paper's law
    # the shipped config (risk_floor as config/smppi_controller.yaml sets it) with the ideal preset
    v_ideal, d_ideal, log_ideal = _drive(SensingModel(load_sensing("ideal"), seed=0, dt=0.1), None)
    np.testing.assert_array_equal(v_ideal, v_plain)
    np.testing.assert_array_equal(d_ideal, d_plain)
    np.testing.assert_array_equal(log_ideal, log_plain)                # the same true states and commands
    assert (d_plain > 0).any()                                          # the law was exercised, not idle
    v_floor, _, _ = _drive(None, 1e9)                                   # a floor above every ΔCα: the law reads none
    assert np.all(v_floor == v_floor.max()) and v_floor.max() > v_plain.min()
