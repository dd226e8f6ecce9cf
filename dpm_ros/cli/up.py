"""``dpm-ros up``: start the closed-loop graph — vehicle_simulator, pi_controller, dpm_estimator,
smppi_controller and optionally bag_recorder — as separate processes, until Ctrl-C.

``--external``: no simulator of ours.  The stack (PI unless your simulator takes v_des,
estimator, controller, recorder) drives whatever publishes odometry on the topics of
``--interface`` (topic names, QoS, frames, sim or wall time, controller trigger: see
``config/interface.yaml`` and msg_docs/driving_your_own_simulator.md).

For machines without ``ros2 launch``; ``launch/drive.launch.py`` starts the same on a full ROS
install.  Settings: ``config/up.yaml`` (``--config``), flags override it.  Node logs go to
``--log-dir``.

DDS: an exported ``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and ``ROS_STATIC_PEERS``
are used as they are (a missing range is ``LOCALHOST``: this machine only); with none of them
exported a free local domain is picked.  What is used is printed at start, so other tools
(``ros2 topic echo``, Foxglove's bridge, your simulator) can join it.

Supervision: the simulator starts once the controller itself reports ready (its latched
``controller/status``, after compiling). SIGINT, SIGTERM or SIGHUP (also with SIGINT ignored, as
``dpm-ros up &`` in a script; under ``nohup`` SIGHUP stays ignored) stop every node: SIGINT to
each, SIGKILL after 30 s; and each node gets SIGTERM if ``up`` itself is killed. A node that dies
is reported by name and exit code or signal; its commands stop, so the simulator's command timeout
brakes the car, and the node is respawned per ``respawn`` in up.yaml (default: PI, estimator,
controller, 3 times each, after 1 s; ``--no-respawn``, ``--respawn-max``, ``--respawn-delay``); the
loop resumes when its outputs come back. A death past the limit, or of a node that is not respawned
(simulator, recorder), stops the graph with exit status 1.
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
                   help="[s sim; with --external: from 'controller ready', whenever your simulator starts: "
                        "seconds of its clock (odometry stamps) with use_sim_time, else wall seconds] "
                        "0 = until Ctrl-C")
    p.add_argument("--external", action="store_true", help="drive an external simulator (no vehicle_simulator)")
    p.add_argument("--interface", type=Path, default=None, help="topic contract YAML (default: config/interface.yaml)")
    p.add_argument("--model", type=Path, default=None,
                   help="model file for the controller (and the estimator with dpm/dpmr); default: the shipped one")
    p.add_argument("--log-dir", type=Path, default=Path("runs/up/logs"))
    p.add_argument("--namespace", default=None, metavar="NS",
                   help="put every node under this ROS namespace (several cars on one domain: /car1/vehicle/odom, "
                        "its own clock /car1/clock; /diagnostics stays global)")
    p.add_argument("--enclaves", default=None, metavar="ROOT",
                   help="SROS2: run each node in the enclave ROOT/<node> (--enclave ros argument; the shipped "
                        "policy's root is /dpm_ros); the keystore comes from ROS_SECURITY_* (msg_docs/deploying.md)")
    p.add_argument("--set", action="append", default=None, metavar="NODE.PARAM=VALUE",
                   help="a node parameter for this run, e.g. smppi_controller.samples=512 or "
                        "dpm_estimator.c_alpha_threshold=90000 (repeatable; wins over --params-file)")
    p.add_argument("--params-file", type=Path, default=None,
                   help="params overlay YAML '<node>: {ros__parameters: {...}}' applied over the shipped node files")
    p.add_argument("--report", type=Path, default=None,
                   help="score the drive from odometry (laps, tracking RMSE, mean speed, time out of lane, "
                        "deadline misses) against --track and write it here (.json or .yaml)")
    p.add_argument("--no-respawn", action="store_true", help="a node that dies stops the graph (no restart)")
    p.add_argument("--respawn-max", type=int, default=None, help="restarts per node (default: up.yaml respawn.max_restarts)")
    p.add_argument("--respawn-delay", type=float, default=None, help="[s wall] before a restart (default: up.yaml respawn.delay)")
    p.set_defaults(func=run)


def load_up_config(path: Path | None) -> dict:
    import yaml

    from dpm_ros.paths import config_file

    path = Path(path) if path else config_file("up.yaml")
    if not path.is_file():
        raise ValueError(f"run settings {path} do not exist")
    doc = yaml.safe_load(path.read_text()) or {}
    known = {"track", "mu", "controller", "mode", "record", "duration", "controller_params", "external",
             "interface", "model", "respawn", "namespace", "enclaves"}
    unknown = set(doc) - known
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)} (known: {sorted(known)})")
    return doc


def settings_from(cfg: dict):
    from dpm_ros.graph.stack import StackSettings

    return StackSettings(controller=str(cfg.get("controller", "dpmr")), track=str(cfg.get("track", "circle")),
                         model=str(cfg.get("model") or ""), interface=str(cfg.get("interface") or ""),
                         external=bool(cfg.get("external", False)), record=str(cfg.get("record") or ""),
                         mode=str(cfg.get("mode") or "realtime"), namespace=str(cfg.get("namespace") or ""),
                         enclaves=str(cfg.get("enclaves") or ""),
                         controller_params=dict(cfg.get("controller_params") or {}))


def with_overrides(settings, args: argparse.Namespace):
    """``--params-file`` then ``--set`` per-node parameters, checked against the nodes' declarations."""
    from dataclasses import replace

    from dpm_ros.graph.overrides import check, load_overlay, merge, parse_set

    layers = [load_overlay(args.params_file)] if getattr(args, "params_file", None) else []
    layers.append(parse_set(getattr(args, "set", None)))
    over = check(merge(*layers))
    if settings.external and "vehicle_simulator" in over:
        raise ValueError("vehicle_simulator parameters do not apply with --external (your simulator is not ours)")
    return replace(settings, node_params=over) if over else settings


def report_recorder(args: argparse.Namespace, iface):
    """The ``--report`` recorder (odometry and commands in a thread of its own), or a null context."""
    import contextlib

    if not getattr(args, "report", None):
        return contextlib.nullcontext()
    from dpm_ros.experiments.drive_report import DriveReportRecorder

    return DriveReportRecorder(iface, namespace=getattr(args, "namespace", None) or "")


def write_drive_report(report, settings, cfg: dict, args: argparse.Namespace) -> None:
    """Score the recorded odometry against ``--track`` and write ``--report`` (also printed)."""
    from dpm_ros.evaluation.drive_score import format_score
    from dpm_ros.experiments.drive_report import write_report
    from dpm_ros.provenance import command_line
    from dpm_ros.track import load_track

    try:
        score = report.score(load_track(settings.track))
    except ValueError as err:
        print(f"up: no report: {err}")
        return
    meta = {"command": command_line(getattr(args, "argv", [])), "controller": settings.controller,
            "track": settings.track, "external": settings.external, "model": settings.model or "shipped",
            "mu": None if settings.external else cfg.get("mu"), "node_params": settings.node_params}
    path = write_report(args.report, score, meta)
    print(f"up: report {path}: {format_score(score)}")


#: [s wall] after SIGINT to every node, the last-resort SIGKILL (the recorder may be finalizing a bag)
STOP_GRACE_S = 30.0
#: [s wall] for the controller's ready report: a first start compiles its model step (every K of the
#: realtime ladder: minutes, ~15 on a loaded 2-core machine; a cached start takes seconds).  A node
#: that dies meanwhile ends the wait at once, so the limit only catches a controller that hangs.
READY_TIMEOUT_S = 1800.0
#: the probe's topics: the readiness report and each respawnable node's output (the loop resumed)
PROBE_TOPICS = ("controller_status", "steering_cmd", "v_des", "pedal_cmd", "cornering_stiffness")
OUTPUT_OF = {"smppi_controller": "steering_cmd", "pi_controller": "pedal_cmd", "dpm_estimator": "cornering_stiffness"}


def respawn_policy(cfg: dict, args: argparse.Namespace):
    from dataclasses import replace

    from dpm_ros.graph.supervisor import RespawnPolicy

    policy = RespawnPolicy.from_config(cfg.get("respawn"))
    if getattr(args, "respawn_max", None) is not None:
        policy = replace(policy, max_restarts=args.respawn_max)
    if getattr(args, "respawn_delay", None) is not None:
        policy = replace(policy, delay=args.respawn_delay)
    if getattr(args, "no_respawn", False):
        policy = replace(policy, nodes=())
    return policy


def ready_pid(probe) -> set[str]:
    """pids of the controllers whose ready report the probe has seen."""
    return {r.values.get("smppi_controller/ready/pid", "") for r in probe.records["controller_status"]
            if r.values.get("smppi_controller/ready/ready") == "true"}


def wait_until_ready(probe, graph, ctrl, timeout: float, log_dir) -> None:
    """Spin until ``ctrl`` (the controller's NodeProcess) reports ready; a node dying meanwhile is an error."""
    from dpm_ros.graph.supervisor import describe_exit, last_error_line

    def done() -> bool:
        return str(ctrl.pid) in ready_pid(probe) or any(not p.running() for p in graph.processes)

    ok = probe.spin_until(done, timeout=timeout)
    dead = [p for p in graph.processes if not p.running()]
    if dead:
        raise RuntimeError("; ".join(f"node {p.label} (pid {p.pid}) died during start-up: {describe_exit(p.returncode)}, "
                                     f"log {p.log_path}; last log line: {last_error_line(p.log_path)}" for p in dead))
    if not ok:
        raise RuntimeError(f"the controller (pid {ctrl.pid}) did not report ready within {timeout:.0f} s; "
                           f"node logs in {log_dir}")


class SimClockEnd:
    """``--duration`` on an external simulator's own clock (``use_sim_time``): true once the odometry
    stamps span ``duration`` from the first one after "controller ready".  Why: a simulator in
    synchronous (lockstep) mode runs as fast as the nodes answer, so wall seconds would make the
    drive's length depend on the machine's load."""

    def __init__(self, probe, duration: float) -> None:
        self.probe, self.duration_ns = probe, round(duration * 1e9)
        self.first: int | None = None
        self.last = 0

    def restart(self) -> None:
        self.probe.records["odom"].clear()
        self.first = None

    def __call__(self) -> bool:
        recs = self.probe.records["odom"]
        if recs:
            stamps = [r.t_ns for r in recs]
            recs.clear()
            self.first = min(stamps) if self.first is None else self.first
            self.last = max(self.last, *stamps)
        return self.first is not None and self.last - self.first >= self.duration_ns - 1000


def supervise(probe, graph, sup, t_end: float | None, until=None) -> str | None:
    """The running graph: report deaths, respawn, say when a respawned node is ready and the loop
    resumed.  Returns why the graph must stop (an error), or None at the normal end (``t_end`` on
    the wall clock, or ``until()`` true)."""
    announced = {str(p.pid) for p in graph.processes if p.label == "smppi_controller"}
    last_seen: dict[str, float] = {}
    resuming: dict[str, float] = {}
    n_respawned = 0
    while t_end is None or time.monotonic() < t_end:
        probe.spin_for(0.2)
        for key in PROBE_TOPICS:
            recs = probe.records[key]
            if recs and key != "controller_status":
                last_seen[key] = recs[-1].wall
                recs.clear()                 # bounded: only the latest arrival matters
        for pid in ready_pid(probe) - announced:
            announced.add(pid)
            print(f"up: smppi_controller ready again (pid {pid})")
        probe.records["controller_status"].clear()
        why = sup.poll()
        if why is not None:
            return why
        if sup.finished is not None or (until is not None and until()):
            return None
        for label, when in sup.respawned[n_respawned:]:
            resuming[label] = when
        n_respawned = len(sup.respawned)
        for label, since in list(resuming.items()):
            keys = {OUTPUT_OF.get(label, "steering_cmd"), "steering_cmd"}
            if all(last_seen.get(k, -1.0) > since for k in keys):
                print(f"up: loop resumed ({', '.join(sorted(keys))} flowing again after the {label} respawn)")
                del resuming[label]
    return None


def run(args: argparse.Namespace) -> int:
    from dpm_ros.graph.env import describe_dds, environment, session_env
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.graph.stack import interface_of, start_stack
    from dpm_ros.graph.supervisor import GraphStopped, Supervisor, describe_exit
    from dpm_ros.paths import config_file

    cfg = load_up_config(args.config)
    for key in ("track", "mu", "controller", "mode", "duration"):
        if getattr(args, key) is not None:
            cfg[key] = getattr(args, key)
    for key in ("record", "interface", "model", "namespace", "enclaves"):
        if getattr(args, key) is not None:
            cfg[key] = str(getattr(args, key))
    if args.external:
        cfg["external"] = True
    settings = with_overrides(settings_from(cfg), args)
    policy = respawn_policy(cfg, args)
    iface = interface_of(settings)
    duration = float(cfg.get("duration") or 0.0)
    env = session_env()
    sim_clock = settings.external and iface.external.use_sim_time and duration > 0
    where = (f"external simulator ({iface.source}; {iface.external.speed_command}, "
             f"{'sim' if iface.external.use_sim_time else 'wall'} time, trigger {iface.external.controller_trigger})"
             if settings.external else f"{settings.track} (μ {cfg.get('mu')}), {cfg.get('mode', 'realtime')}")
    print(f"up: {settings.controller.upper()} on {where}, ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, "
          f"logs in {args.log_dir}; Ctrl-C, SIGTERM or SIGHUP stops")
    print(f"up: DDS {describe_dds(env)}; {policy.describe()}")
    if settings.namespace:
        print(f"up: namespace {settings.namespace} (its clock {settings.namespace}/clock; /diagnostics global)")
    if settings.external and duration > 0:
        print(f"up: --duration {duration:g} s of " + ("the simulator's clock (use_sim_time)" if sim_clock
                                                     else "wall time") + " from 'controller ready'")
    why = None
    with environment(env), GraphMonitor(topics=PROBE_TOPICS + (("odom",) if sim_clock else ()),
                                        interface=iface, namespace=settings.namespace) as probe, \
            NodeGraph(env=env, log_dir=args.log_dir) as graph, report_recorder(args, iface) as report:
        probe.guard = graph.check_stopped     # a stop signal whose raise a C++ frame lost still stops
        try:
            procs = start_stack(graph, settings)
            print("up: started " + ", ".join(f"{p.label} (pid {p.pid})" for p in graph.processes))
            # our simulator starts once the controller itself says it is ready (it compiles first):
            # no failsafe braking at t0, and no other publisher on the command topics can pass for it
            ctrl = procs["smppi_controller"]
            wait_until_ready(probe, graph, ctrl, READY_TIMEOUT_S, args.log_dir)
            print(f"up: smppi_controller ready (pid {ctrl.pid})")
            until = SimClockEnd(probe, duration) if sim_clock else None
            if until is not None:
                until.restart()
            if report is not None:
                report.restart()            # the report (like --duration) counts from "controller ready"
            if settings.record:
                from dpm_ros.graph.stack import recorded_topics, recorder_follows

                topics = recorded_topics(iface, settings.namespace)
                if not probe.spin_until(lambda: recorder_follows(probe, topics), timeout=60.0):
                    raise RuntimeError(f"the recorder did not subscribe to the running topics within 60 s; logs in {args.log_dir}")
            finishers = ()
            if settings.external:
                print(f"up: waiting for odometry on {iface.topics['odom'].absolute}")
            else:
                # the first step waits until every odometry reader is matched (PI, controller, estimator, recorder, --report)
                readers = 2 + ("dpm_estimator" in procs) + bool(settings.record) + (report is not None)
                sim = {"mode": cfg.get("mode", "realtime"), "track": settings.track, "max_duration": duration,
                       "wait_for_subscribers": readers, "wait_for_all_outputs": bool(settings.record)}
                if settings.interface:
                    sim["interface"] = str(Path(settings.interface).resolve())
                if cfg.get("mu") is not None:
                    sim["mu"] = float(cfg["mu"])
                from dpm_ros.graph.stack import placement, scoped_files

                sim_proc = graph.start("vehicle_simulator",
                                       params_files=scoped_files(settings, [config_file("vehicle_simulator.yaml")],
                                                                 graph.log_dir),
                                       params={**sim, **settings.node_params.get("vehicle_simulator", {})},
                                       **placement(settings, "vehicle_simulator"))
                print(f"up: started vehicle_simulator (pid {sim_proc.pid})")
                finishers = ("vehicle_simulator",)     # its clean exit at max_duration ends the run
            t_end = time.monotonic() + duration if settings.external and duration > 0 and not sim_clock else None
            sup = Supervisor(graph, policy, finishers=finishers)
            why = supervise(probe, graph, sup, t_end, until)
            if why is not None:
                print(f"up: {why}; stopping the graph")
        except GraphStopped as stop:
            print(f"up: {stop} received; stopping every node (SIGINT, SIGKILL after {STOP_GRACE_S:g} s)")
        except Exception as err:
            stop = graph.stop_received()
            if stop is None:
                raise
            # the signal's raise landed in a C++ call, which turned it into this error: still the stop
            print(f"up: {stop} received (it interrupted: {type(err).__name__}: {err}); stopping every node "
                  f"(SIGINT, SIGKILL after {STOP_GRACE_S:g} s)")
        probe.guard = None
        rcs = graph.stop_all(timeout=STOP_GRACE_S)
    print("up: exit codes " + ", ".join(f"{k} {v} ({describe_exit(v)})" for k, v in rcs.items()))
    if report is not None:
        write_drive_report(report, settings, cfg, args)
    left = [p for p in graph.processes if p.running()]
    if left:
        print("up: still running: " + ", ".join(f"{p.label} pid {p.pid}" for p in left))
    return 0 if why is None and all(v in (0, None) for v in rcs.values()) else 1
