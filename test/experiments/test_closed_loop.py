"""Closed-loop driving: SMPPI with the shipped models holds the circle; the graph equals in-process."""

from __future__ import annotations

import numpy as np
import pytest

from dpm_ros.experiments.closed_loop import run_closed_loop
from dpm_ros.experiments.graph_closed_loop import GraphLoopConfig, run_graph_closed_loop
from dpm_ros.models.defaults import load_default_model
from dpm_ros.models.latent_estimator import LatentEstimator, configured_threshold
from dpm_ros.mppi.settings import build_controller, load_controller_settings
from dpm_ros.track import load_track

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_ffnn_smppi_drives_a_lap_of_the_circle():
    v = load_controller_settings(overrides={"model": "ffnn", "samples": 128, "v_ref": 8.0, "compile": False})
    track = load_track("circle", mu=0.8)
    res = run_closed_loop(track, build_controller(v, track), None, laps=1, max_time=40.0)
    assert res.laps_completed == 1 and not res.left_track
    assert res.rmse < 1.0, res.rmse
    assert 6.5 < res.mean_speed < 8.5


def test_dpmr_over_the_graph_equals_in_process():
    ov = {"model": "dpm", "samples": 32, "horizon": 10, "risk_aware": True, "compile": False}
    graph = run_graph_closed_loop(GraphLoopConfig(track="circle", laps=1, max_time=3.0, mu=0.5, controller=ov,
                                                  estimator={}))
    v = load_controller_settings(overrides=ov)
    track = load_track("circle", mu=0.5)
    model = load_default_model("dpm")[0]
    th = configured_threshold("dpm", model)                  # the node's rule: its yaml, else the calibration
    assert th == pytest.approx(121630.2)                      # dpm_ros/models/default/dpm.calibration.yaml
    ref = run_closed_loop(track, build_controller(v, track), LatentEstimator(model, th), laps=1, max_time=3.0)
    assert len(graph.log) == len(ref.log) == 30
    np.testing.assert_allclose(graph.log.column("yaw"), ref.log.column("yaw"), rtol=0, atol=1e-12)  # quaternion
    for col in ("x", "y", "vx", "vy", "r", "steer_cmd", "v_des", "throttle_cmd", "brake_cmd"):
        np.testing.assert_array_equal(graph.log.column(col), ref.log.column(col), err_msg=col)
    np.testing.assert_array_equal(graph.extra["delta_c_alpha"], ref.extra["delta_c_alpha"])
    assert np.nanmax(ref.extra["delta_c_alpha"]) > 0          # the risk signal is live, not constant
    # odometry -> command, seen by the monitor; the first steps are skipped as in the benchmark (the
    # monitor's first odometry can arrive after the controller answered it: discovery is still settling)
    lat = graph.extra["state_to_command_s"][5:]
    assert lat.size >= 20 and np.all(lat > 0) and np.all(lat < 30.0)
