"""The two-host benchmark's report pieces without ROS or namespaces: first plan, recovery, the figure."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

from dpm_ros.experiments import multihost_plot
from dpm_ros.experiments.drive_log import COLUMNS, DriveLog
from dpm_ros.experiments.multihost import first_plan, recovery_report

RESULTS = Path(__file__).resolve().parents[2] / "results" / "multihost"


def test_first_plan_is_the_earliest_stamp_and_none_without_plans():
    plans = [(5.0, 0.7, 9.1, 100.0, 0), (4.0, 0.5, 3.0, 1e12, 0)]     # (wall, stamp, v_ref, ΔCα, held)
    assert first_plan(plans) == {"first_plan_v_ref": 3.0, "first_plan_delta_c_alpha": 1e12}
    assert first_plan([])["first_plan_v_ref"] is None


def test_recovery_counts_the_sim_time_after_the_link_returned_and_v_ref_around_it():
    log = DriveLog()
    for k in range(200):
        log.append(**{c: 0.0 for c in COLUMNS} | {"t": 0.1 * k})
    res = SimpleNamespace(log=log, left_track=False)
    plans = [(1.0, 9.0, 7.5, 2000.0, 0), (5.0, 12.5, 7.6, 2000.0, 1), (6.0, 13.0, 6.0, 30000.0, 3)]
    rec = recovery_report(res, plans, {"wall_down": 2.0, "wall_up": 4.0}, {"t_sim_up": 12.4})
    assert abs(rec["sim_s_after_up"] - (19.9 - 12.4)) < 1e-9 and rec["left_track"] is False
    assert (rec["v_ref_before_cut"], rec["v_ref_first_after_up"], rec["v_ref_min_after_up"]) == (7.5, 7.6, 6.0)
    assert rec["risk_held"] == 3
    assert recovery_report(res, plans, {"wall_down": 2.0}, {}) == {}             # the link never came back


def test_the_link_cut_figure_is_drawn_from_the_committed_run(tmp_path):
    shutil.copytree(RESULTS / "link_cut", tmp_path / "link_cut")
    shutil.copyfile(RESULTS / "multihost.json", tmp_path / "multihost.json")
    assert multihost_plot.main([str(tmp_path / "multihost.json")]) == 0
    assert (tmp_path / "link_cut.png").stat().st_size > 10_000
    (tmp_path / "bad.json").write_text(json.dumps({"nothing": 1}))
    assert multihost_plot.main([str(tmp_path / "bad.json")]) == 2
