"""Realtime stacks use the triggers the docs give for realtime (issue [G]): the controller on its own
timer (msg_docs/smppi_controller.md: ``timer`` is for simulators that do not wait), the PI on every
odometry with the newest v_des; lockstep keeps the parameter files' odom / v_des answers."""

from __future__ import annotations

import yaml

from dpm_ros.graph.stack import StackSettings, controller_node_params, interface_of, pi_node_params
from dpm_ros.paths import config_file


def triggers(settings: StackSettings) -> tuple[str, str]:
    iface = interface_of(settings)
    files = {n: yaml.safe_load(config_file(f"{n}.yaml").read_text())[n]["ros__parameters"]
             for n in ("smppi_controller", "pi_controller")}
    ctrl = {**files["smppi_controller"], **controller_node_params(settings, iface)}
    pi = {**files["pi_controller"], **pi_node_params(settings, iface)}
    return ctrl["trigger"], pi["trigger"]


def test_realtime_runs_the_controller_on_its_timer_and_the_pi_on_odometry():
    assert StackSettings().mode == "realtime"                      # dpm-ros up's default, as config/up.yaml
    assert triggers(StackSettings(mode="realtime")) == ("timer", "odom")


def test_lockstep_answers_each_odometry_and_pairs_v_des():
    assert triggers(StackSettings(mode="lockstep")) == ("odom", "v_des")


def test_external_follows_the_interface_file(tmp_path):
    assert triggers(StackSettings(external=True)) == ("timer", "odom")      # config/interface.yaml's default
    f = tmp_path / "sim.yaml"
    f.write_text(yaml.safe_dump({"external": {"controller_trigger": "odom"}}))
    assert triggers(StackSettings(external=True, interface=str(f)))[0] == "odom"


def test_up_passes_its_mode_to_the_stack():
    from dpm_ros.cli.up import settings_from

    assert settings_from({"mode": "lockstep"}).mode == "lockstep"
    assert settings_from({}).mode == "realtime"


def test_a_controller_params_trigger_still_wins():
    assert triggers(StackSettings(mode="realtime", controller_params={"trigger": "odom"}))[0] == "odom"
