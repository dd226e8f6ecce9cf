"""Result rows of the control experiments: the race track's top speed on dry road, the circle's limit."""

from __future__ import annotations

import math

import pytest

from dpm_ros.experiments.closed_loop import ClosedLoopResult
from dpm_ros.experiments.control_experiments import Run, summary_row, top_speed_on
from dpm_ros.experiments.control_report import table
from dpm_ros.experiments.drive_log import COLUMNS, DriveLog
from dpm_ros.track import load_track


def log_of(speeds_mu):
    log = DriveLog()
    for i, (vx, mu) in enumerate(speeds_mu):
        log.append(**{c: 0.0 for c in COLUMNS} | {"t": 0.1 * i, "vx": vx, "mu_min": mu})
    return log


def test_top_speed_counts_only_the_dry_road():
    log = log_of([(9.0, 1.0), (12.0, 0.4), (10.5, 1.0), (11.0, 0.99)])
    assert top_speed_on(log, 0.99) == 11.0
    assert math.isnan(top_speed_on(log_of([(5.0, 0.4)]), 0.99))


def test_race_track_rows_report_the_top_speed_and_the_circle_rows_do_not():
    res = ClosedLoopResult(log=log_of([(10.0, 1.0), (8.0, 0.4)]), laps_completed=1, left_track=False, rmse=0.5,
                           mean_speed=9.0, seconds_per_step=0.01)
    row = summary_row(Run("dpmr", "racetrack_790", None, 1), res, load_track("racetrack_790"))
    assert row["top_speed_high_mu"] == 10.0 and row["top_speed_high_mu_ratio"] == pytest.approx(10.0 / 11.11)
    assert "Top speed on the μ = 1.0 road" in "\n".join(table([row]))
    circ = summary_row(Run("dpmr", "circle", 0.5, 1), res, load_track("circle", mu=0.5))
    assert "top_speed_high_mu" not in circ
    assert circ["mean_speed_ratio"] == pytest.approx(9.0 / math.sqrt(0.5 * 9.81 * 20.0))
