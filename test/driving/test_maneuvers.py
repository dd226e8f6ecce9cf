"""The four training maneuvers driven in-process on the simulator (60 s each at μ = 1.0 and 0.4).

Measured with seed 0 when the thresholds were set (60 s runs; β over speeds > 3 m/s includes the
kinematic slip of tight low-speed turns, β over > 6 m/s hardly does):

==========  ====  ========  =======  ======  ==========  ==========  ============  ==========
maneuver    μ     on track  mean vx  max vx  max |β| >3  max |β| >6  max |α_rear|  r crossings
==========  ====  ========  =======  ======  ==========  ==========  ============  ==========
zigzag      1.0   1.000     4.13     5.78    0.16        -           0.02          44
zigzag      0.4   1.000     4.13     5.78    0.14        -           0.04          44
high_speed  1.0   1.000     10.11    11.09   0.13        0.13        0.08          7
high_speed  0.4   1.000     8.55     11.14   0.22        0.09        0.05          4
slide       1.0   -         6.17     11.07   0.28        0.15        0.09          16
slide       0.5   -         6.02     10.44   0.27        0.18        0.23          14
slide       0.4   -         6.87     10.80   1.27 (spin) 1.01        1.37          20
random      1.0   -         5.60     11.23   0.26        0.18        0.10          14
random      0.4   -         5.60     11.23   0.25        0.11        0.07          12
==========  ====  ========  =======  ======  ==========  ==========  ============  ==========

high_speed ends with a lateral budget of 9.00 m/s² at μ = 1.0 (no slide seen) and 3.99 m/s² at
μ = 0.4 (41 slide steps); random motion visits 15 of 16 (δ, v_des) cells.
(β = atan2(vy, |vx|) from odometry; α_rear is the simulator's ground truth, logged for evaluation.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dpm_ros.driving import (
    MANEUVERS,
    V_MAX,
    DriverState,
    HighSpeed,
    ManeuverDriver,
    RandomMotion,
    Slide,
    ZigZag,
    make_driver,
    yaw_through_quaternion,
)
from dpm_ros.experiments.drive_log import compare_logs
from dpm_ros.experiments.maneuver_drive import ManeuverDriveConfig, run_maneuver_drive
from dpm_ros.track import TrackError, load_track
from dpm_ros.vehicle import load_vehicle_params

STEER_MAX = float(load_vehicle_params()["steering.max_angle"])


def slip(log) -> tuple[np.ndarray, np.ndarray]:
    vx, vy = log.column("vx"), log.column("vy")
    return np.abs(np.arctan2(vy, np.maximum(np.abs(vx), 1e-3))), np.hypot(vx, vy)


def on_track_fraction(log, track) -> float:
    return 1.0 - float(np.mean(track.is_outside(log.column("x"), log.column("y"))))


# ---- every maneuver, both friction extremes -----------------------------------------------------
@pytest.mark.parametrize("mu", [1.0, 0.4])
@pytest.mark.parametrize("maneuver", MANEUVERS)
def test_commands_respect_limits_and_the_car_moves(maneuver_run, maneuver, mu):
    log, driver, _ = maneuver_run(maneuver, mu)
    assert len(log) == 600
    steer, v_des, vx = log.column("steer_cmd"), log.column("v_des"), log.column("vx")
    assert np.all(np.isfinite(steer)) and np.all(np.isfinite(v_des))
    assert np.abs(steer).max() <= STEER_MAX
    assert v_des.min() >= 0.0 and v_des.max() <= V_MAX
    assert np.abs(log.column("steer")).max() <= STEER_MAX + 1e-9  # applied angle
    # speed follows v_des through the PI: at most a few percent above v_max
    assert vx.max() <= 1.06 * V_MAX
    x, y = log.column("x"), log.column("y")
    assert np.sum(np.hypot(np.diff(x), np.diff(y))) > 150.0  # drove: ≥ 150 m in the minute
    assert isinstance(driver, ManeuverDriver) and driver.name == maneuver


@pytest.mark.parametrize("maneuver", ["zigzag", "high_speed"])
def test_track_maneuvers_stay_on_the_track(maneuver_run, maneuver):
    log, _, track = maneuver_run(maneuver, 1.0)
    assert on_track_fraction(log, track) >= 0.95  # measured 1.000
    log, _, track = maneuver_run(maneuver, 0.4)
    assert on_track_fraction(log, track) >= 0.80  # measured 1.000


def test_zigzag_is_slow_and_weaves(maneuver_run):
    log, _, _ = maneuver_run("zigzag", 1.0)
    vx, r = log.column("vx"), log.column("r")
    assert 3.0 <= vx[100:].mean() <= 6.5 and vx.max() <= 7.0  # measured 4.1 / 5.8
    # the weave: the yaw rate changes sign far more often than the track's corners would ask
    hs_log, _, _ = maneuver_run("high_speed", 1.0)
    crossings = int(np.sum(np.diff(np.sign(r[np.abs(r) > 0.02])) != 0))
    hs_r = hs_log.column("r")
    hs_crossings = int(np.sum(np.diff(np.sign(hs_r[np.abs(hs_r) > 0.02])) != 0))
    assert crossings >= 15 and crossings >= 3 * hs_crossings, (crossings, hs_crossings)


def test_high_speed_is_fast_and_adapts_its_budget_to_friction(maneuver_run):
    log1, d1, _ = maneuver_run("high_speed", 1.0)
    log4, d4, _ = maneuver_run("high_speed", 0.4)
    zz, _, _ = maneuver_run("zigzag", 1.0)
    assert log1.column("vx").max() >= 0.93 * V_MAX  # measured 11.09
    assert log1.column("vx").mean() >= 8.5  # measured 10.1
    assert log4.column("vx").mean() >= 7.0  # measured 8.55
    assert log1.column("vx").mean() >= 1.8 * zz.column("vx").mean()
    # the driver never sees μ: it learns from sliding that μ = 0.4 allows less lateral acceleration
    assert d1.slide_steps == 0 and d1.a_lat == pytest.approx(d1.a_lat_max)
    assert d4.slide_steps > 0 and d4.a_lat < 0.6 * d1.a_lat  # measured 3.99 vs 9.0
    assert log4.column("vx").mean() < log1.column("vx").mean()


def test_slide_reaches_large_slip_angles(maneuver_run):
    log, driver, _ = maneuver_run("slide", 0.5)
    beta, speed = slip(log)
    assert beta[speed > 3.0].max() > 0.18  # measured 0.27
    assert beta[speed > 6.0].max() > 0.12  # measured 0.18
    assert np.abs(log.column("alpha_rear")[speed > 3.0]).max() > 0.12  # measured 0.23
    zz, _, _ = maneuver_run("zigzag", 0.4)
    assert np.abs(log.column("alpha_rear")).max() > 2.0 * np.abs(zz.column("alpha_rear")).max()
    assert driver.actions_done >= 6  # measured 9
    log4, _, _ = maneuver_run("slide", 0.4)
    beta4, speed4 = slip(log4)
    assert beta4[speed4 > 3.0].max() > 0.5  # measured 1.29: it spins on μ = 0.4 (and catches it)
    for lg in (log, log4):
        assert np.hypot(lg.column("x"), lg.column("y")).max() < 250.0  # stays in its arena


def test_random_motion_covers_the_input_space(maneuver_run):
    log, _, _ = maneuver_run("random", 1.0)
    steer, v_des = log.column("steer_cmd"), log.column("v_des")
    assert steer.min() < -0.8 * STEER_MAX and steer.max() > 0.8 * STEER_MAX  # measured ±0.49
    assert v_des.min() < 1.0 and v_des.max() > 0.8 * V_MAX  # measured 0.0 / 10.9
    hist, _, _ = np.histogram2d(steer, v_des, bins=(4, 4), range=((-STEER_MAX, STEER_MAX), (0.0, V_MAX)))
    assert np.count_nonzero(hist) >= 10, hist  # of 16 (δ, v_des) cells
    # smooth: the command moves by less than the steering actuator's rate limit allows per step, mostly
    rate = np.abs(np.diff(steer)) / 0.1
    assert np.percentile(rate, 90) < 0.7


# ---- determinism ----------------------------------------------------------------------------------
@pytest.mark.parametrize("maneuver", MANEUVERS)
def test_same_seed_same_log_other_seed_other_log(maneuver):
    track = load_track("six_corner" if maneuver in ("zigzag", "high_speed") else "flat_ground", mu=0.7)

    def run(seed):
        return run_maneuver_drive(ManeuverDriveConfig(track=track, maneuver=maneuver, duration=20.0, seed=seed))

    a, b, c = run(3), run(3), run(4)
    assert compare_logs(a, b, yaw_atol=0.0) == (True, "identical")
    same, _ = compare_logs(a, c)
    assert not same


def test_driver_uses_its_own_generator_only():
    np.random.seed(1)
    a = RandomMotion(seed=5)
    np.random.seed(2)
    b = RandomMotion(seed=5)
    state = (0.0, 0.0, 0.0, 5.0, 0.0, 0.0)
    assert [a.command(0.1 * k, state) for k in range(50)] == [b.command(0.1 * k, state) for k in range(50)]


# ---- unit behaviour ---------------------------------------------------------------------------------
@pytest.mark.parametrize("cls", [ZigZag, HighSpeed])
def test_off_track_slows_down_and_steers_back(cls):
    track = load_track("six_corner")
    driver = cls(track, seed=0)
    x, y, yaw = track.start_pose
    for side in (1.0, -1.0):  # 8 m left / right of the centre line (half width 5 m), heading along it
        px, py = x - side * 8.0 * math.sin(yaw), y + side * 8.0 * math.cos(yaw)
        assert track.is_outside(px, py)
        steer, v_des = driver.command(1.0, (px, py, yaw, 8.0, 0.0, 0.0))
        assert v_des <= driver.v_recover
        assert steer * side < -0.1  # toward the centre line


def test_target_behind_after_a_spin_gets_full_lock():
    track = load_track("six_corner")
    driver = HighSpeed(track, seed=0)
    x, y, yaw = track.start_pose
    steer, v_des = driver.command(0.0, (x, y, yaw + math.pi - 0.3, 2.0, 0.0, 0.0))  # facing backwards
    assert abs(steer) == STEER_MAX


def test_non_finite_odometry_gives_a_stop_without_advancing():
    driver = RandomMotion(seed=1)
    ref = RandomMotion(seed=1)
    assert driver.command(0.0, (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)) == (0.0, 0.0)
    state = (1.0, 2.0, 0.3, 4.0, 0.1, 0.05)
    assert driver.command(0.1, state) == ref.command(0.1, state)


def test_v_max_caps_v_des():
    driver = Slide(seed=0, v_max=5.0)
    state = DriverState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert max(driver.command(0.1 * k, state)[1] for k in range(300)) <= 5.0


def test_make_driver_refuses_bad_requests():
    with pytest.raises(TrackError, match="centre line"):
        make_driver("zigzag", load_track("flat_ground"))
    with pytest.raises(TrackError):
        make_driver("high_speed", None)
    with pytest.raises(ValueError, match="unknown maneuver"):
        make_driver("drift")
    with pytest.raises(ValueError, match="seed"):
        make_driver("slide", seed=-1)
    with pytest.raises(ValueError, match="v_max"):
        make_driver("random", v_max=0.0)
    assert isinstance(make_driver("slide", load_track("six_corner")), Slide)  # flat maneuvers ignore it


@settings(max_examples=200, deadline=None)
@given(st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False))
def test_yaw_through_quaternion_is_what_the_node_reads(yaw):
    from dpm_ros.nodes.messages import quaternion_to_yaw, yaw_to_quaternion

    assert yaw_through_quaternion(yaw) == quaternion_to_yaw(yaw_to_quaternion(yaw))
