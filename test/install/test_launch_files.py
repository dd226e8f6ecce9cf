"""Launch files: valid Python, only launch_ros Node actions for executables this package installs,
parameter files that exist.  (ros2 launch itself is not on PyPI; a full ROS install runs them.)"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = sorted((ROOT / "launch").glob("*.launch.py"))


def _nodes() -> set[str]:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "NODES":
            return set(ast.literal_eval(node.value))
    raise AssertionError("NODES not found in setup.py")


def test_there_is_a_launch_file():
    assert LAUNCH


@pytest.mark.parametrize("path", LAUNCH, ids=lambda p: p.name)
def test_launch_file_references_installed_executables(path):
    tree = ast.parse(path.read_text())
    fn = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"]
    assert fn, "generate_launch_description() missing"
    executables, params = set(), set()
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "Node":
            kw = {k.arg: k.value for k in call.keywords}
            assert ast.literal_eval(kw["package"]) == "dpm_ros"
            executables.add(ast.literal_eval(kw["executable"]))
        if isinstance(call, ast.Constant) and isinstance(call.value, str) and call.value.endswith(".yaml"):
            params.add(call.value)
    assert executables and executables <= _nodes()
    for name in params:
        assert (ROOT / "config" / name).is_file(), name


def _load_with_stub_launch(monkeypatch, path):
    """Import a launch file against minimal stand-ins of launch / launch_ros (not on PyPI)."""
    import importlib.util
    import sys
    import types

    class Config:
        def __init__(self, key):
            self.key = key

        def perform(self, context):
            return context[self.key]

    class Node:
        def __init__(self, **kw):
            self.kw = kw

    def recorder(kind):
        """A stand-in action class that keeps its arguments (``.kind``, ``.args``, ``.kw``)."""
        def init(self, *args, **kw):
            self.kind, self.args, self.kw = kind, args, kw
        return type(kind, (), {"__init__": init})

    stubs = {"launch": {"LaunchDescription": list},
             "launch.actions": {"DeclareLaunchArgument": recorder("DeclareLaunchArgument"),
                                "OpaqueFunction": lambda **k: k,
                                "RegisterEventHandler": recorder("RegisterEventHandler"),
                                "EmitEvent": recorder("EmitEvent")},
             "launch.conditions": {"IfCondition": recorder("IfCondition")},
             "launch.event_handlers": {"OnProcessExit": recorder("OnProcessExit")},
             "launch.events": {"Shutdown": recorder("Shutdown")},
             "launch.substitutions": {"LaunchConfiguration": Config},
             "launch_ros": {}, "launch_ros.actions": {"Node": Node}, "ament_index_python": {},
             "ament_index_python.packages": {"get_package_share_directory": lambda p: str(ROOT)}}
    for name, attrs in stubs.items():
        mod = types.ModuleType(name)
        mod.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("launch_under_test", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_drive_launch_external_starts_no_simulator_and_follows_the_interface(monkeypatch, tmp_path):
    import yaml

    mod = _load_with_stub_launch(monkeypatch, ROOT / "launch" / "drive.launch.py")
    base = dict(controller="dpmr", track="circle", mu="0.5", mode="realtime", record="false", bag="b",
                external="false", interface="", model="", respawn="true", respawn_delay="1.0", respawn_max_retries="3",
                namespace="")
    assert [n.kw["executable"] for n in mod._graph(base)] == [
        "vehicle_simulator", "pi_controller", "dpm_estimator", "smppi_controller"]
    # respawned as under `dpm-ros up`: PI, estimator, controller, never the simulator
    assert {n.kw["executable"]: (n.kw.get("respawn"), n.kw.get("respawn_max_retries")) for n in mod._graph(base)} == {
        "vehicle_simulator": (None, None), "pi_controller": (True, 3), "dpm_estimator": (True, 3),
        "smppi_controller": (True, 3)}
    assert not any(n.kw.get("respawn") for n in mod._graph({**base, "respawn": "false"}))
    f = tmp_path / "sim.yaml"
    f.write_text(yaml.safe_dump({"topics": {"odom": "/sim/odom"},
                                 "external": {"speed_command": "v_des", "use_sim_time": False}}))
    nodes = {n.kw["executable"]: n.kw["parameters"][1]
             for n in mod._graph({**base, "external": "true", "interface": str(f), "record": "true"})}
    assert set(nodes) == {"dpm_estimator", "smppi_controller", "bag_recorder"}     # no simulator, no PI
    assert nodes["smppi_controller"]["trigger"] == "timer" and nodes["smppi_controller"]["use_sim_time"] is False
    assert nodes["smppi_controller"]["interface"] == str(f.resolve())
    assert "/sim/odom" in nodes["bag_recorder"]["topics"]


def test_scripted_drive_ends_the_launch_when_the_profile_is_done(monkeypatch):
    """exit_when_done (default true) reaches profile_driver, and its exit shuts the launch down."""
    mod = _load_with_stub_launch(monkeypatch, ROOT / "launch" / "scripted_drive.launch.py")
    actions = mod.generate_launch_description()
    args = {a.args[0]: a.kw["default_value"] for a in actions if getattr(a, "kind", "") == "DeclareLaunchArgument"}
    assert args["exit_when_done"] == "true"
    (driver,) = [a for a in actions if hasattr(a, "kw") and a.kw.get("executable") == "profile_driver"]
    overrides = driver.kw["parameters"][1]
    assert overrides["exit_when_done"].key == "exit_when_done"          # the argument, not a constant
    (handler,) = [a for a in actions if getattr(a, "kind", "") == "RegisterEventHandler"]
    assert handler.kw["condition"].args[0].key == "exit_when_done"
    (on_exit,) = handler.args
    assert on_exit.kind == "OnProcessExit" and on_exit.kw["target_action"] is driver
    (emit,) = on_exit.kw["on_exit"]
    assert emit.kind == "EmitEvent" and emit.kw["event"].kind == "Shutdown"
    from dpm_ros.nodes.profile_driver import SPECS

    assert "exit_when_done" in {s.name for s in SPECS}


def _declared(executable: str) -> set[str]:
    import importlib

    return {s.name for s in importlib.import_module(f"dpm_ros.nodes.{executable}").SPECS} | {"use_sim_time"}


def test_launch_parameter_dicts_name_only_declared_parameters(monkeypatch, tmp_path):
    """launch_ros writes a dict of parameters under '/**' (the node's namespace is unspecified), where an
    unknown name only warns at start (a shared section): so the launch files are checked here."""
    import yaml

    scripted = _load_with_stub_launch(monkeypatch, ROOT / "launch" / "scripted_drive.launch.py")
    nodes = [a for a in scripted.generate_launch_description() if hasattr(a, "kw") and "executable" in a.kw]
    drive = _load_with_stub_launch(monkeypatch, ROOT / "launch" / "drive.launch.py")
    base = dict(controller="dpmr", track="circle", mu="0.5", mode="realtime", record="true", bag="b",
                external="false", interface="", model="", respawn="true", respawn_delay="1.0", respawn_max_retries="3",
                namespace="")
    f = tmp_path / "sim.yaml"
    f.write_text(yaml.safe_dump({"external": {"speed_command": "pedals", "use_sim_time": False}}))
    nodes += [*drive._graph(base), *drive._graph({**base, "external": "true", "interface": str(f)})]
    for node in nodes:
        for item in node.kw["parameters"]:
            if isinstance(item, dict):
                unknown = set(item) - _declared(node.kw["executable"])
                assert not unknown, f"{node.kw['executable']}: {unknown}"


def test_drive_launch_realtime_runs_the_documented_realtime_triggers(monkeypatch):
    """mode:=realtime (the default): controller trigger timer, PI trigger odom; lockstep leaves the files' odom / v_des."""
    mod = _load_with_stub_launch(monkeypatch, ROOT / "launch" / "drive.launch.py")
    base = dict(controller="dpm", track="circle", mu="0.5", mode="realtime", record="false", bag="b",
                external="false", interface="", model="", respawn="true", respawn_delay="1.0", respawn_max_retries="3",
                namespace="")
    for mode, want in (("realtime", {"smppi_controller": "timer", "pi_controller": "odom"}), ("lockstep", {})):
        got = {n.kw["executable"]: n.kw["parameters"][1]["trigger"] for n in mod._graph({**base, "mode": mode})
               if "trigger" in n.kw["parameters"][1]}
        assert got == want, mode


def test_drive_launch_namespace_puts_every_node_and_its_clock_under_the_car(monkeypatch):
    """namespace:=car1 (issue [H], as `dpm-ros up --namespace car1`): every node in /car1, /clock
    remapped to /car1/clock, the recorder's topics under /car1; no namespace: nothing added."""
    mod = _load_with_stub_launch(monkeypatch, ROOT / "launch" / "drive.launch.py")
    base = dict(controller="dpmr", track="circle", mu="0.5", mode="lockstep", record="true", bag="b",
                external="false", interface="", model="", respawn="true", respawn_delay="1.0", respawn_max_retries="3",
                namespace="car1")
    nodes = mod._graph(base)
    assert len(nodes) == 5
    for n in nodes:
        assert n.kw["namespace"] == "/car1" and n.kw["remappings"] == [("/clock", "/car1/clock")], n.kw["executable"]
    (rec,) = [n for n in nodes if n.kw["executable"] == "bag_recorder"]
    assert "/car1/vehicle/odom" in rec.kw["parameters"][1]["topics"] and "/car1/clock" in rec.kw["parameters"][1]["topics"]
    import yaml

    for n in nodes:    # the shipped file, keyed under the car (rcl reads 'node:' as '/node': it would not apply)
        (key,) = yaml.safe_load(open(n.kw["parameters"][0]).read())
        assert key == f"/car1/{n.kw['executable']}"
    assert not any("namespace" in n.kw or "remappings" in n.kw for n in mod._graph({**base, "namespace": ""}))
