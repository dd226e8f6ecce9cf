"""``dpm-ros up``: start the closed-loop graph — vehicle_simulator, pi_controller, dpm_estimator,
smppi_controller and optionally bag_recorder — as separate processes, until Ctrl-C.

``--external``: no simulator of ours.  The stack (PI unless your simulator takes v_des,
estimator, controller, recorder) drives whatever publishes odometry on the topics of
``--interface`` (topic names, QoS, frames, sim or wall time, controller trigger: see
``config/interface.yaml`` and msg_docs/driving_your_own_simulator.md).

For machines without ``ros2 launch``; ``launch/drive.launch.py`` starts the same on a full ROS
install.  Settings: ``config/up.yaml`` (``--config``), flags override it.  Node logs go to
``--log-dir``; the DDS domain is this machine only (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``)
with the ``ROS_DOMAIN_ID`` of the environment (or a free one), printed at start so other tools
(``ros2 topic echo``, Foxglove's bridge, your simulator) can join it.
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
    p.add_argument("--duration", type=float, default=None,
                   help="[s sim; wall with --external] 0 = until Ctrl-C")
    p.add_argument("--external", action="store_true", help="drive an external simulator (no vehicle_simulator)")
    p.add_argument("--interface", type=Path, default=None, help="topic contract YAML (default: config/interface.yaml)")
    p.add_argument("--model", type=Path, default=None,
                   help="model file for the controller (and the estimator with dpm/dpmr); default: the shipped one")
    p.add_argument("--log-dir", type=Path, default=Path("runs/up/logs"))
    p.set_defaults(func=run)


def load_up_config(path: Path | None) -> dict:
    import yaml

    from dpm_ros.paths import config_file

    path = Path(path) if path else config_file("up.yaml")
    if not path.is_file():
        raise ValueError(f"run settings {path} do not exist")
    doc = yaml.safe_load(path.read_text()) or {}
    known = {"track", "mu", "controller", "mode", "record", "duration", "controller_params", "external",
             "interface", "model"}
    unknown = set(doc) - known
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)} (known: {sorted(known)})")
    return doc


def settings_from(cfg: dict):
    from dpm_ros.graph.stack import StackSettings

    return StackSettings(controller=str(cfg.get("controller", "dpmr")), track=str(cfg.get("track", "circle")),
                         model=str(cfg.get("model") or ""), interface=str(cfg.get("interface") or ""),
                         external=bool(cfg.get("external", False)), record=str(cfg.get("record") or ""),
                         controller_params=dict(cfg.get("controller_params") or {}))


def run(args: argparse.Namespace) -> int:
    from dpm_ros.graph.env import environment, session_env
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.graph.stack import interface_of, start_stack
    from dpm_ros.paths import config_file

    cfg = load_up_config(args.config)
    for key in ("track", "mu", "controller", "mode", "duration"):
        if getattr(args, key) is not None:
            cfg[key] = getattr(args, key)
    for key in ("record", "interface", "model"):
        if getattr(args, key) is not None:
            cfg[key] = str(getattr(args, key))
    if args.external:
        cfg["external"] = True
    settings = settings_from(cfg)
    iface = interface_of(settings)
    duration = float(cfg.get("duration") or 0.0)
    env = session_env()
    where = (f"external simulator ({iface.source}; {iface.external.speed_command}, "
             f"{'sim' if iface.external.use_sim_time else 'wall'} time, trigger {iface.external.controller_trigger})"
             if settings.external else f"{settings.track} (μ {cfg.get('mu')}), {cfg.get('mode', 'realtime')}")
    print(f"up: {settings.controller.upper()} on {where}, ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, "
          f"logs in {args.log_dir}; Ctrl-C stops")
    with environment(env), GraphMonitor(topics=("steering_cmd", "v_des"), interface=iface) as probe, \
            NodeGraph(env=env, log_dir=args.log_dir) as graph:
        procs = start_stack(graph, settings)
        # our simulator starts once the controller is ready (it compiles first): no failsafe braking at t0
        if not probe.wait_for_publishers(timeout=300.0):
            raise RuntimeError(f"the controller did not come up within 300 s; node logs in {args.log_dir}")
        if settings.record:
            from dpm_ros.graph.stack import recorded_topics, recorder_follows

            topics = recorded_topics(iface)
            if not probe.spin_until(lambda: recorder_follows(probe, topics), timeout=60.0):
                raise RuntimeError(f"the recorder did not subscribe to the running topics within 60 s; logs in {args.log_dir}")
        watched = None
        if settings.external:
            print(f"up: controller ready; waiting for odometry on {iface.topics['odom'].absolute}")
        else:
            # the first step waits until every odometry reader is matched (PI, controller, estimator, recorder)
            readers = 2 + ("dpm_estimator" in procs) + bool(settings.record)
            sim = {"mode": cfg.get("mode", "realtime"), "track": settings.track, "max_duration": duration,
                   "wait_for_subscribers": readers, "wait_for_all_outputs": bool(settings.record)}
            if settings.interface:
                sim["interface"] = str(Path(settings.interface).resolve())
            if cfg.get("mu") is not None:
                sim["mu"] = float(cfg["mu"])
            watched = graph.start("vehicle_simulator", params_files=[config_file("vehicle_simulator.yaml")],
                                  params=sim)
        t_end = time.monotonic() + duration if settings.external and duration > 0 else None
        try:
            while all(p.running() for p in graph.processes) and (t_end is None or time.monotonic() < t_end):
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("up: stopping")
        rcs = graph.stop_all(timeout=30.0)
    print("up: exit codes " + ", ".join(f"{k} {v}" for k, v in rcs.items()))
    return 0 if all(v in (0, None) for v in rcs.values()) else 1
