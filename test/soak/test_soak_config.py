"""The soak's own settings (no ROS, no run)."""

from __future__ import annotations

import pytest

from dpm_ros.cli.up import READY_TIMEOUT_S
from dpm_ros.soak.soak import START_TIMEOUT_S, SoakConfig


def test_the_soak_waits_at_least_as_long_as_up_for_the_controller() -> None:
    # a first realtime start loads/compiles every rung of the K ladder (> 600 s at load 10 measured):
    # a soak that gives up before up does reports a failure up would not have had
    assert START_TIMEOUT_S > READY_TIMEOUT_S


@pytest.mark.parametrize("kw", [{"minutes": 0}, {"mode": "fast"}, {"sample_s": -1}])
def test_bad_settings_are_one_line_errors(kw) -> None:
    with pytest.raises(ValueError):
        SoakConfig(**kw)
