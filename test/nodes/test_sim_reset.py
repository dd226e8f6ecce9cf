"""vehicle_simulator's ~/reset restarts the episode at t = 0 (issue [F]; msg_docs/reset_service.md).

Before, the published time kept running through a reset, so no node could tell a new episode:
the PI kept its integrator, the controller its history and warm start.  Time going back is the
stamp protocol's "new timeline" (dpm_ros.stamps); these are the simulator's side of it, in-process.
"""

from __future__ import annotations

from std_srvs.srv import Trigger

from dpm_ros.nodes.messages import pedal_cmd_msg, steering_cmd_msg
from dpm_ros.nodes.vehicle_simulator import RESET_MIN_EPISODE_NS, VehicleSimulatorNode


def reset(sim):
    return sim._on_reset(Trigger.Request(), Trigger.Response())


def drive(sim, steps: int) -> None:
    for _ in range(steps):
        sim._on_steering(steering_cmd_msg(sim.now_ns, 0.05))
        sim._on_pedals(pedal_cmd_msg(sim.now_ns, 0.3, 0.0))
        sim._step()


def test_reset_restarts_time_and_forgets_the_old_timeline(make):
    sim = make(VehicleSimulatorNode, start_v=0.0, publish_ground_truth=False, track="flat_ground")
    clocks = []
    sim.pub_clock.publish = lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec)
    drive(sim, 30)
    assert sim.now_ns == 3 * 10**9 and sim.sim.observation.x > 0.5
    res = reset(sim)
    assert res.success and "restarts at t = 0 (was 3.000 s)" in res.message, res.message
    assert sim.now_ns == 0 and clocks[-1] == 0                       # /clock went back: a new timeline
    assert abs(sim.sim.observation.x) < 1e-9 and sim.cmd_stamp == {"steering": -1, "pedals": -1}
    assert not any(sim.have_cmd.values())
    drive(sim, 5)                                                    # commands of the new timeline are taken
    assert sim.now_ns == 5 * 10**8 and sim.cmd_stamp["steering"] == 4 * 10**8


def test_reset_too_soon_to_tell_is_refused_and_at_zero_is_the_start_again(make):
    sim = make(VehicleSimulatorNode, start_v=0.0, publish_ground_truth=False, track="flat_ground")
    assert reset(sim).success and sim.now_ns == 0                     # at t = 0: a re-sent request
    drive(sim, RESET_MIN_EPISODE_NS // 10**8)                        # exactly stamp_window old
    res = reset(sim)
    assert not res.success and "stamp_window" in res.message, res.message
    assert sim.now_ns == RESET_MIN_EPISODE_NS                        # nothing changed
    drive(sim, 1)
    assert reset(sim).success and sim.now_ns == 0
