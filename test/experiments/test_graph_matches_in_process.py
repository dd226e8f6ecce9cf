"""The lockstep ROS graph and the in-process loop compute the same drive, float for float."""

from __future__ import annotations

from dpm_ros.control.pi import load_pi_gains
from dpm_ros.control.profile import ScriptedProfile
from dpm_ros.experiments.drive_log import compare_logs
from dpm_ros.experiments.graph_drive import GraphDriveConfig, run_graph_drive
from dpm_ros.experiments.scripted_drive import ScriptedDriveConfig, run_scripted_drive
from dpm_ros.track import load_track

# Launch, a corner through the low-friction corner patches of the six-corner track, a stop.
PROFILE = ScriptedProfile(t=(0.0, 1.0, 6.0, 8.0, 12.0, 14.0), steer=(0.0, 0.0, 0.1, -0.05, 0.0, 0.0),
                          v_des=(0.0, 9.0, 9.0, 7.0, 7.0, 0.0), name="graph_vs_in_process")
CORNER_MU = [0.45, 0.55, 0.65, 0.75, 0.85, 0.95]


def test_graph_and_in_process_runs_are_identical(tmp_path):
    duration = 15.0
    graph = run_graph_drive(GraphDriveConfig(track="six_corner", corner_mu=CORNER_MU, profile=PROFILE,
                                             duration=duration, log_dir=tmp_path / "logs"))
    ref = run_scripted_drive(ScriptedDriveConfig(track=load_track("six_corner", corner_mu=CORNER_MU),
                                                 profile=PROFILE, duration=duration, gains=load_pi_gains()))
    assert len(ref) == round(duration / 0.1)
    same, why = compare_logs(ref, graph.log)
    assert same, why
    # the run did something: it moved, turned and stopped
    assert max(ref.column("vx")) > 7.0 and abs(ref.column("r")).max() > 0.1 and ref.column("vx")[-1] < 2.0


def test_compare_logs_notices_a_difference():
    ref = run_scripted_drive(ScriptedDriveConfig(track=load_track("flat_ground"), profile=PROFILE, duration=3.0))
    other = run_scripted_drive(ScriptedDriveConfig(track=load_track("flat_ground", mu=0.9), profile=PROFILE,
                                                   duration=3.0))
    assert compare_logs(ref, ref)[0]
    same, why = compare_logs(ref, other)
    assert not same and "column" in why
