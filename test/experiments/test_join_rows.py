"""The graph runners' drive-log rows: lockstep (answers by stamp) and realtime (commands held by arrival)."""

from types import SimpleNamespace as NS

import numpy as np

from dpm_ros.experiments.graph_closed_loop import join_held
from dpm_ros.experiments.graph_drive import join_records

STATUS = {"engine_rpm": "1500", "mu_fl": "0.9", "mu_fr": "0.8", "mu_rl": "0.7", "mu_rr": "1.0"}


def fake_monitor(n: int, late_steer_at: int | None = None) -> NS:
    """n steps; command k answers odometry k and arrives before odometry k+1 (0.05 s after odometry k)."""
    rec: dict[str, list] = {k: [] for k in ("odom", "steering_cmd", "v_des", "pedal_cmd", "actuators",
                                            "front_axle_wrench", "rear_axle_wrench", "slip_angles", "vehicle_status")}
    for k in range(n):
        t, wall = k * 100_000_000, k * 0.1
        rec["odom"].append(NS(t_ns=t, wall=wall, x=k, y=0.0, yaw=0.0, vx=5.0 + k, vy=0.1 * k, r=0.01 * k))
        steer_wall = wall + (0.25 if k == late_steer_at else 0.05)
        rec["steering_cmd"].append(NS(t_ns=t, wall=steer_wall, steer=0.01 * k))
        rec["v_des"].append(NS(t_ns=t, wall=wall + 0.05, v_des=6.0 + k))
        rec["pedal_cmd"].append(NS(t_ns=t, wall=wall + 0.05, throttle=0.1 * k, brake=0.0))
        rec["actuators"].append(NS(t_ns=t, steer=0.02 * k, gear=2))
        rec["front_axle_wrench"].append(NS(t_ns=t, fy=100.0 * k))
        rec["rear_axle_wrench"].append(NS(t_ns=t, fy=200.0 * k))
        rec["slip_angles"].append(NS(t_ns=t, alpha_front=0.001 * k, alpha_rear=0.002 * k))
        rec["vehicle_status"].append(NS(t_ns=t, values=STATUS))
    rec["steering_cmd"].sort(key=lambda r: r.wall)
    return NS(records=rec)


def same(column, expected) -> None:
    np.testing.assert_allclose(column, expected, rtol=0, atol=0)


def test_lockstep_rows_pair_by_stamp():
    log = join_records(fake_monitor(5))
    same(log.column("steer_cmd"), [0.01 * k for k in range(5)])
    same(log.column("fy_rear"), [200.0 * k for k in range(5)])
    same(log.column("mu_min"), [0.7] * 5)
    assert len(join_records(fake_monitor(5), limit=3)) == 3


def test_realtime_rows_hold_the_newest_command_that_had_arrived():
    log = join_held(fake_monitor(5))
    # the command answering odometry k arrives after it: row k holds command k-1 (row 0: nothing yet)
    same(log.column("steer_cmd"), [0.0] + [0.01 * k for k in range(4)])
    same(log.column("v_des"), [0.0] + [6.0 + k for k in range(4)])
    same(log.column("throttle_cmd"), [0.0] + [0.1 * k for k in range(4)])
    same(log.column("steer"), [0.02 * k for k in range(5)])       # the simulator's own, by stamp
    late = join_held(fake_monitor(5, late_steer_at=2))              # command 2 arrives late, after 3
    same(late.column("steer_cmd")[3:], [0.01, 0.03])     # row 3: command 1 still held; row 4: command 3


def test_save_log_writes_the_log_and_the_columns_of_its_length(tmp_path):
    from dpm_ros.experiments.control_experiments import save_log

    log = join_records(fake_monitor(4))
    res = NS(log=log, extra={"delta_c_alpha": [0.0, 1.0, 2.0, 3.0], "v_ref": [1.0, 2.0]})   # v_ref: wrong length
    path = save_log(tmp_path / "runs" / "a.csv", res)
    assert path.read_text().count("\n") == 5                                  # header + 4 rows
    same(np.loadtxt(tmp_path / "runs" / "a.delta_c_alpha.csv"), [0.0, 1.0, 2.0, 3.0])
    assert not (tmp_path / "runs" / "a.v_ref.csv").exists()
