"""Where a node's parameters come from (dpm_ros.param_sources, no ROS): files, -p names, shared sections."""

from __future__ import annotations

from dpm_ros.param_sources import params_file_error, ros_args_error, ros_param_args, rule_error, sections, shared_only


def test_ros_args_blocks_files_and_names():
    argv = ["node", "--x", "--ros-args", "-r", "__node:=a", "--params-file", "f.yaml", "-p", "kp:=1",
            "--param", "pi_controller:ki:=2", "--", "-p", "not_ros:=1", "--ros-args", "--params-file", "g.yaml"]
    args = ros_param_args(argv)
    assert args.files == ["f.yaml", "g.yaml"]
    assert args.cli_names == {"kp", "ki"}
    assert ("-r", "__node:=a") in args.rules


def test_sections_flatten_nested_names_and_namespaces():
    doc = {"/**": {"ros__parameters": {"use_sim_time": True}},
           "ns": {"pi_controller": {"ros__parameters": {"kp": 1.0, "group": {"a": 1}}}}}
    assert dict(sections(doc)) == {"/**": {"use_sim_time": True}, "/ns/pi_controller": {"kp": 1.0, "group.a": 1}}


def test_only_names_from_wildcard_sections_are_shared(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters: {mode: lockstep, track: circle, gain: 1}\n"
                 "pi_controller:\n  ros__parameters: {track: x}\n"
                 "other:\n  ros__parameters: {gain: 2}\n")
    argv = ["pi", "--ros-args", "--params-file", str(f), "-p", "gain:=3"]
    assert shared_only(["mode", "track", "gain"], argv, "/pi_controller") == {"mode"}
    assert shared_only(["mode", "track"], argv, "/ns/pi_controller") == {"mode", "track"}


def test_params_file_errors_are_one_line(tmp_path):
    assert "no such file" in params_file_error(str(tmp_path / "missing.yaml"))
    assert "not a file" in params_file_error(str(tmp_path))
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1,\n")
    assert "not valid YAML at line" in params_file_error(str(bad))
    empty = tmp_path / "empty.yaml"
    empty.write_text("kp: 1\n")
    assert "ros__parameters" in params_file_error(str(empty))
    good = tmp_path / "good.yaml"
    good.write_text("pi_controller:\n  ros__parameters: {kp: 1}\n")
    assert params_file_error(str(good)) is None
    for reason in (params_file_error(str(bad)), params_file_error(str(empty))):
        assert "\n" not in reason


def test_rules_rcl_would_refuse():
    assert rule_error("-p", "kp:=1") is None and rule_error("-p", "kp:=''") is None
    assert "no value" in rule_error("-p", "kp:=")
    assert "name:=value" in rule_error("-p", "kp")
    assert "not valid YAML" in rule_error("-p", "kp:=[1,")
    assert "from:=to" in rule_error("-r", "foo")
    assert ros_args_error(["n", "--ros-args", "-p", "kp:=1"]) is None
    assert "no value" in ros_args_error(["n", "--ros-args", "-p", "kp:="])
    assert ros_args_error(["n", "--ros-args", "--params-file"]) == "--params-file needs a value after it"


def test_node_fqn_follows_remaps():
    from dpm_ros.param_sources import node_fqn

    assert node_fqn(["n"], "pi_controller") == "/pi_controller"
    assert node_fqn(["n", "--ros-args", "-r", "__node:=pi2", "-r", "__ns:=/car"], "pi_controller") == "/car/pi2"


def test_names_set_for_this_node_leave_out_wildcards_and_other_nodes(tmp_path):
    from dpm_ros.param_sources import names_set_for

    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters: {shared: 1}\npi_controller:\n  ros__parameters: {own: 1}\n"
                 "other:\n  ros__parameters: {theirs: 1}\n")
    argv = ["n", "--ros-args", "--params-file", str(f), "-p", "a:=1", "-p", "pi_controller:b:=1", "-p", "other:c:=1"]
    assert names_set_for(argv, "/pi_controller") == {"own", "a", "b"}
