"""``dpm-ros up``: start the closed-loop graph — vehicle_simulator, pi_controller, dpm_estimator,
smppi_controller and optionally bag_recorder — as separate processes, until Ctrl-C.

For machines without ``ros2 launch``; ``launch/drive.launch.py`` starts the same on a full ROS
install.  Settings: ``config/up.yaml`` (``--config``), flags override it.  Node logs go to
``--log-dir``; the DDS domain is this machine only (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``)
with the ``ROS_DOMAIN_ID`` of the environment (or a free one), printed at start so other tools
(``ros2 topic echo``, Foxglove's bridge) can join it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("up", help="start the whole closed-loop graph as processes (until Ctrl-C)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", type=Path, default=None, help="run settings YAML (default: config/up.yaml)")
    p.add_argument("--track", default=None)
    p.add_argument("--mu", type=float, default=None)
    p.add_argument("--controller", choices=("dpmr", "dpm", "ffnn"), default=None)
    p.add_argument("--mode", choices=("realtime", "lockstep"), default=None)
    p.add_argument("--record", type=Path, default=None, help="bag directory")
    p.add_argument("--duration", type=float, default=None, help="[s sim] 0 = until Ctrl-C")
    p.add_argument("--log-dir", type=Path, default=Path("runs/up/logs"))
    p.set_defaults(func=run)


def load_up_config(path: Path | None) -> dict:
    import yaml

    from dpm_ros.paths import config_file

    path = Path(path) if path else config_file("up.yaml")
    if not path.is_file():
        raise ValueError(f"run settings {path} do not exist")
    doc = yaml.safe_load(path.read_text()) or {}
    known = {"track", "mu", "controller", "mode", "record", "duration", "controller_params"}
    unknown = set(doc) - known
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)} (known: {sorted(known)})")
    return doc


def run(args: argparse.Namespace) -> int:
    from dpm_ros.experiments.control_experiments import controller_params
    from dpm_ros.graph.env import environment, session_env
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.paths import config_file

    cfg = load_up_config(args.config)
    for key in ("track", "mu", "controller", "mode", "duration"):
        if getattr(args, key) is not None:
            cfg[key] = getattr(args, key)
    if args.record is not None:
        cfg["record"] = str(args.record)
    kind = cfg.get("controller", "dpmr")
    if kind not in ("dpmr", "dpm", "ffnn"):
        raise ValueError(f"controller must be dpmr, dpm or ffnn, got {kind!r}")
    track = str(cfg.get("track", "circle"))
    ctrl = {**controller_params(kind), "track": track, **(cfg.get("controller_params") or {})}
    # the simulator's first step waits until every odometry reader is matched (PI, controller, estimator,
    # recorder), so a recording starts with t0
    readers = 2 + bool(ctrl["risk_aware"]) + bool(cfg.get("record"))
    sim = {"mode": cfg.get("mode", "realtime"), "track": track, "max_duration": float(cfg.get("duration") or 0.0),
           "wait_for_subscribers": readers, "wait_for_all_outputs": bool(cfg.get("record"))}
    if cfg.get("mu") is not None:
        sim["mu"] = float(cfg["mu"])
    env = session_env()
    print(f"up: {kind.upper()} on {track} (μ {cfg.get('mu')}), {sim['mode']}, ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, "
          f"logs in {args.log_dir}; Ctrl-C stops")
    from dpm_ros.graph.monitor import GraphMonitor

    with environment(env), GraphMonitor(topics=("steering_cmd", "v_des", "pedal_cmd")) as probe, \
            NodeGraph(env=env, log_dir=args.log_dir) as graph:
        if cfg.get("record"):
            graph.start("bag_recorder", params_files=[config_file("bag_recorder.yaml")],
                        params={"output": str(cfg["record"]), "compression": "zstd"})
        graph.start("pi_controller", params_files=[config_file("pi_controller.yaml")])
        if ctrl["risk_aware"]:
            graph.start("dpm_estimator", params_files=[config_file("dpm_estimator.yaml")])
        graph.start("smppi_controller", params_files=[config_file("smppi_controller.yaml")], params=ctrl)
        # the simulator starts once the controller is ready (it compiles first): no failsafe braking at t0
        if not probe.wait_for_publishers(timeout=300.0):
            raise RuntimeError(f"the controller did not come up within 300 s; node logs in {args.log_dir}")
        simulator = graph.start("vehicle_simulator", params_files=[config_file("vehicle_simulator.yaml")], params=sim)
        try:
            while simulator.running() and all(p.running() for p in graph.processes):
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("up: stopping")
        rcs = graph.stop_all(timeout=30.0)
    print("up: exit codes " + ", ".join(f"{k} {v}" for k, v in rcs.items()))
    return 0 if all(v in (0, None) for v in rcs.values()) else 1
