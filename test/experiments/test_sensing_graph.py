"""With the simulator's ``sensing`` on, the lockstep graph gives the in-process floats: the same
odometry messages (noisy, late, some lost; stamp = the state's time) and the same commands
answering each of them (msg_docs/sensing.md)."""

from __future__ import annotations

import pytest
import torch

from dpm_ros.experiments.closed_loop import run_closed_loop
from dpm_ros.experiments.graph_closed_loop import GraphLoopConfig, run_graph_closed_loop
from dpm_ros.models.defaults import load_default_model
from dpm_ros.models.latent_estimator import LatentEstimator, configured_threshold
from dpm_ros.mppi.settings import build_controller, load_controller_settings
from dpm_ros.track import load_track
from dpm_ros.vehicle.sensing import SensingModel, load_sensing

PRESET = """presets:
  rough:
    vx: {white_std: 0.05, bias_std: 0.05, bias_tau: 5.0}
    vy: {white_std: 0.05}
    r: {white_std: 0.005, bias_std: 0.002, bias_tau: 10.0}
    x: {white_std: 0.2}
    latency: 0.1
    jitter: 0.1
    drop_rate: 0.1
"""


@pytest.mark.long      # a lockstep graph of four node processes
def test_dpmr_with_sensing_over_the_graph_equals_in_process(tmp_path):
    torch.set_num_threads(1)
    f = tmp_path / "sensing.yaml"
    f.write_text(PRESET)
    spec = f"{f}:rough"
    ov = {"model": "dpm", "samples": 32, "horizon": 10, "risk_aware": True, "compile": False}
    captured = {}
    run_graph_closed_loop(GraphLoopConfig(track="circle", laps=1, max_time=4.0, mu=0.5, controller=ov,
                                          estimator={}, sim_params={"sensing": spec, "sensing_seed": 5},
                                          on_monitor=lambda m: captured.setdefault("mon", m)))
    v = load_controller_settings(overrides=ov)
    track = load_track("circle", mu=0.5)
    model = load_default_model("dpm")[0]
    est = LatentEstimator(model, configured_threshold("dpm", model))
    sensing = SensingModel(load_sensing(spec), seed=5)
    ref = run_closed_loop(track, build_controller(v, track), est, laps=1, max_time=4.0, sensing=sensing)
    assert sensing.dropped + sensing.superseded > 0           # the case is exercised
    sensed = {int(row[0]): row for row in ref.extra["sensed"]}
    mon = captured["mon"]
    from dpm_ros.graph.monitor import unique_by_stamp

    odom = {r.t_ns: r for r in unique_by_stamp(mon.odom)}
    steer = {r.t_ns: r.steer for r in unique_by_stamp(mon.records["steering_cmd"])}
    vdes = {r.t_ns: r.v_des for r in unique_by_stamp(mon.records["v_des"])}
    pedals = {r.t_ns: (r.throttle, r.brake) for r in unique_by_stamp(mon.records["pedal_cmd"])}
    common = sorted(set(odom) & set(sensed) & set(steer) & set(pedals))
    assert len(common) >= 25
    # the graph stops after 40 odometry messages, the in-process loop after 40 steps: compare up to its last
    assert {ns for ns in odom if ns <= max(sensed)} == set(sensed)   # the same messages, the same losses
    for ns in common:
        s, o = sensed[ns], odom[ns]
        assert (o.x, o.y, o.vx, o.vy, o.r) == tuple(s[1:6]), ns
        assert (steer[ns], vdes[ns], *pedals[ns]) == tuple(s[6:10]), ns
