"""Critics against hand values, the cost map, the state history and the v_ref rise limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from dpm_ros.control.history import StateHistory
from dpm_ros.mppi.costmap import CostMap
from dpm_ros.mppi.costs import CircleTracking, CostContext, SlipPenalty, SpeedTracking, default_costs
from dpm_ros.mppi.rollout import Trajectories
from dpm_ros.track import load_track


def traj(**kw):
    base = {k: torch.zeros(1, 2, dtype=torch.float64) for k in ("px", "py", "yaw", "vx", "vy", "r")}
    base.update({k: torch.tensor([v], dtype=torch.float64) for k, v in kw.items()})
    return Trajectories(**base)


def test_critics_hand_values():
    t = traj(px=[20.0, 0.0], py=[0.0, 23.0], vx=[10.0, 5.0], vy=[0.5, -2.0])
    ctx = CostContext(v_ref=8.0)
    np.testing.assert_allclose(SpeedTracking()(t, ctx).numpy(), [[4.0, 9.0]])
    np.testing.assert_allclose(CircleTracking(20.0)(t, ctx).numpy(), [[0.0, 9.0]])
    slip = SlipPenalty(threshold=0.1, hard=10000.0)(t, ctx).numpy()
    a1, a2 = math.atan(0.05), math.atan(0.4)
    np.testing.assert_allclose(slip, [[a1 ** 2, a2 ** 2 + 10000.0]])


def test_cost_map_matches_the_track():
    track = load_track("circle")
    m = CostMap(track, resolution=0.25)
    pts = torch.tensor([[20.0, 0.0], [0.0, 27.5], [0.0, 28.6], [5.0, 5.0], [200.0, 0.0], [math.nan, 0.0]])
    vals = m(pts[:, 0], pts[:, 1]).tolist()
    assert vals == [0.0, 0.0, 1.0, 1.0, 1.0, 1.0]
    flat = CostMap(load_track("flat_ground"))
    assert flat(torch.tensor([1e4]), torch.tensor([0.0])).item() == 0.0
    costs = default_costs(track)
    assert [c.name for c in costs.critics] == ["track", "circle", "slip", "speed"]
    assert costs.by_name("track").weight == 10000.0
    costs.by_name("circle").enabled = False
    t = traj(px=[30.0, 30.0], py=[0.0, 0.0], vx=[8.0, 8.0])
    assert costs(t, CostContext(8.0)).item() == pytest.approx(20000.0)


def test_track_margin_moves_the_boundary_inward_on_both_sides():
    track = load_track("circle")                     # R = 20 m, width 16 m: edges at 12 and 28 m
    pts = torch.tensor([[26.5, 0.0], [27.5, 0.0], [13.5, 0.0], [12.5, 0.0], [20.0, 0.0]])
    assert CostMap(track, edge_margin=0.0)(pts[:, 0], pts[:, 1]).tolist() == [0.0, 0.0, 0.0, 0.0, 0.0]
    assert CostMap(track, edge_margin=1.0)(pts[:, 0], pts[:, 1]).tolist() == [0.0, 1.0, 0.0, 1.0, 0.0]
    costs = default_costs(track, edge_margin=1.0)
    t = traj(px=[27.5, 20.0], py=[0.0, 0.0], vx=[8.0, 8.0])
    assert costs.by_name("track")(t, CostContext(8.0)).sum().item() == 1.0
    with pytest.raises(ValueError, match="edge margin"):
        CostMap(track, edge_margin=8.0)              # no lane left
    with pytest.raises(ValueError, match="edge margin"):
        CostMap(track, edge_margin=-0.5)


def test_absorbing_track_cost_makes_leaving_later_cheaper_than_a_short_excursion():
    from dpm_ros.mppi.costs import TrackBoundary

    m = CostMap(load_track("circle"))
    # sample 0 leaves at step 1 and comes back at step 2 (a fast excursion); sample 1 leaves at step 3
    px = torch.tensor([[20.0, 29.0, 20.0, 20.0], [20.0, 20.0, 20.0, 29.0]])
    t = Trajectories(px, torch.zeros_like(px), *(torch.zeros_like(px) for _ in range(4)))
    per_step = TrackBoundary(m)(t, CostContext(8.0)).sum(dim=1).tolist()
    absorbing = TrackBoundary(m, absorbing=True)(t, CostContext(8.0)).sum(dim=1).tolist()
    assert per_step == [1.0, 1.0]              # the paper's per-step M cannot tell them apart
    assert absorbing == [3.0, 1.0]             # leaving ends the run: the early exit costs every later step
    assert default_costs(load_track("circle"), absorbing=True).by_name("track").absorbing


def test_state_history_windows_gaps_resends_and_nan():
    h = StateHistory(length=4, dt=0.1)
    ns = lambda k: k * 100_000_000  # noqa: E731
    for k in range(3):
        h.push(ns(k), (k, 0, 0), (0.1 * k, 5.0))
    w = h.window(ns(3), (3.0, 0.0, 0.0))
    np.testing.assert_allclose(w[:, 0], [3, 2, 1, 0])
    np.testing.assert_allclose(w[0, 3:], [0.2, 5.0])              # last command in u_k's slot
    h.push(ns(2), (99, 0, 0), (9, 9))                              # a resend of the last step: ignored
    np.testing.assert_allclose(h.window(ns(3), (3.0, 0, 0))[:, 0], [3, 2, 1, 0])
    w = h.window(ns(5), (5.0, 0.0, 0.0))                           # a gap: padded with the current state
    np.testing.assert_allclose(w[:, 0], [5, 5, 5, 5])
    h.push(ns(3), (math.nan, 0, 0), (0, 0))                        # NaN restarts
    assert not h.full and h.restarts == 1


def test_dpmr_v_ref_falls_at_once_and_rises_slowly():
    from dpm_ros.mppi import RiskSpeedLaw, SMPPIConfig
    from dpm_ros.mppi.controller import DrivingController
    from dpm_ros.mppi.costs import CostFunction
    class Hold(torch.nn.Module):
        def forward(self, h):
            return torch.zeros(h.shape[0], 3, dtype=h.dtype)

    ctl = DrivingController(Hold(), CostFunction([SpeedTracking()]), SMPPIConfig(samples=4, horizon=3),
                            RiskSpeedLaw(v_max=11.0, v_min=3.0, w1=1.5), v_ref=11.0, v_ref_rise=0.5)
    assert ctl.v_ref(0.0) == pytest.approx(11.0)
    low = ctl.v_ref(1e6)
    assert low == pytest.approx(3.0)
    assert ctl.v_ref(0.0) == pytest.approx(3.05)                  # 0.5 m/s² × 0.1 s
