"""The closed loop split over two hosts: simulator + PI on one, estimator + controller on the other.

The hosts are two network namespaces joined by a veth pair (:mod:`dpm_ros.graph.netns`); DDS
finds the other side by ``ROS_STATIC_PEERS`` (its address) with ``ROS_AUTOMATIC_DISCOVERY_RANGE
=LOCALHOST`` — the ROS docs' "this machine and these peers" setting, so nothing is multicast
(Jazzy's rmw_fastrtps: a LOCALHOST node still reaches its static peers; SUBNET would add
multicast, OFF reaches nobody, measured in ``test/graph/test_multihost.py``).  The run itself is
:func:`dpm_ros.experiments.graph_closed_loop.run_graph_closed_loop`, unchanged, executed by a
worker process on the vehicle host (its monitor sees odometry where the car is, so state ->
command spans the link both ways); the planner's nodes are started on the other host with
``ip netns exec`` as their argv prefix.

A lost link: ``cut_at`` [s sim] both veth ends go down for ``cut_s`` wall seconds, then up.  The
planner's sim-time clock (``/clock`` from the simulator) stops with the link, so it stops
commanding; the vehicle side's PI (v_des stale) and simulator (steering stale) run the safe stop
of msg_docs/failsafe.md; :func:`link_cut_report` counts what happened from the vehicle side's
records and /diagnostics.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

VEHICLE_SIDE = ("vehicle_simulator", "pi_controller")
PLANNER_SIDE = ("dpm_estimator", "smppi_controller")


@dataclass(frozen=True)
class SplitRun:
    """One drive; the same settings run on one host and on two."""

    mode: str = "lockstep"                   # lockstep | realtime
    track: str = "circle"
    mu: float = 0.5
    laps: int = 1
    max_time: float = 40.0                   # [s sim]
    controller: dict = field(default_factory=lambda: {"model": "dpm", "risk_aware": True, "samples": 64,
                                                      "horizon": 15, "compile": False})
    estimator: dict | None = field(default_factory=dict)
    cut_at: float | None = None              # [s sim] the link goes down (two hosts only)
    cut_s: float = 2.0                       # [s wall] down for this long
    sim_params: dict = field(default_factory=dict)   # vehicle_simulator parameters (e.g. speed_factor)
    startup_timeout: float = 300.0


def dds_env(domain: int, peer: str | None, base: dict | None = None) -> dict[str, str]:
    """The environment a user sets on one host: their domain, LOCALHOST and the other host as static peer
    (through :func:`dpm_ros.graph.env.user_ros_env`, the path every ``dpm-ros`` command takes)."""
    from dpm_ros.graph.env import DDS_VARS, user_ros_env

    src = {k: v for k, v in (os.environ if base is None else base).items() if k not in DDS_VARS}
    src.update({"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    if peer:
        src["ROS_STATIC_PEERS"] = peer
    src.pop("DPM_ROS_ISOLATED_DOMAIN", None)
    return user_ros_env(src)


def summary(res) -> dict[str, Any]:
    """What the two runs are compared on, plus the latency percentiles [ms] (steps 5.. as the benchmark)."""
    import numpy as np

    lat = np.asarray(res.extra.get("state_to_command_s", []), dtype=float)[5:] * 1e3
    return {"laps": int(res.laps_completed), "left_track": bool(res.left_track), "rmse_m": float(res.rmse),
            "steps": len(res.log), "mean_speed": float(res.mean_speed), "wall_s": float(res.extra.get("wall_s", math.nan)),
            "latency_ms": ({"n": int(lat.size), "p50": float(np.percentile(lat, 50)), "p99": float(np.percentile(lat, 99)),
                            "max": float(lat.max())} if lat.size else {"n": 0})}


def _loop_config(run: SplitRun, env: dict, log_dir: Path, **extra):
    from dpm_ros.experiments.graph_closed_loop import GraphLoopConfig

    return GraphLoopConfig(track=run.track, laps=run.laps, max_time=run.max_time, mu=run.mu,
                           controller=dict(run.controller), estimator=run.estimator, log_dir=log_dir, env=env,
                           mode=run.mode, startup_timeout=run.startup_timeout, sim_params=dict(run.sim_params), **extra)


def run_one_host(run: SplitRun, domain: int, log_dir: Path) -> tuple[dict, Path]:
    """The reference: every node on this host (loopback only); returns the summary and the drive CSV."""
    from dpm_ros.experiments.graph_closed_loop import run_graph_closed_loop

    log_dir = Path(log_dir)
    diag = DiagnosticsLog()
    res = run_graph_closed_loop(_loop_config(run, dds_env(domain, None), log_dir, on_monitor=diag.attach))
    csv = res.log.write_csv(log_dir / "drive.csv")
    return {**summary(res), **first_plan(diag.plans)}, csv


def first_plan(plans) -> dict[str, Any]:
    """The first DPM-R plan's v_ref and ΔCα (-1: none used); v_ref at the law's v_min means it planned
    before the estimator's first ΔCα came in."""
    if not plans:
        return {"first_plan_v_ref": None, "first_plan_delta_c_alpha": None}
    _, _, v, d, _ = min(plans, key=lambda p: p[1])
    return {"first_plan_v_ref": v, "first_plan_delta_c_alpha": d}


def run_two_hosts(run: SplitRun, hosts, domain: int, log_dir: Path, timeout: float = 900.0) -> dict:
    """Run the worker on ``hosts.b`` (vehicle) with the planner nodes on ``hosts.a``; its JSON result.

    ``hosts``: a :class:`dpm_ros.graph.netns.HostPair`.  Raises RuntimeError with the worker's output
    tail when it fails."""
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    job = {"run": asdict(run), "domain": domain, "log_dir": str(log_dir),
           "vehicle": {"namespace": hosts.b.namespace, "address": hosts.b.address, "device": hosts.b.device},
           "planner": {"namespace": hosts.a.namespace, "address": hosts.a.address, "device": hosts.a.device}}
    spec = log_dir / "job.json"
    out = log_dir / "result.json"
    spec.write_text(json.dumps(job, indent=1))
    argv = [*hosts.b.prefix, sys.executable, "-m", "dpm_ros.experiments.multihost", str(spec), str(out)]
    with open(log_dir / "worker.log", "wb") as fh:
        proc = subprocess.run(argv, env=dds_env(domain, hosts.a.address), stdout=fh, stderr=subprocess.STDOUT,
                              timeout=timeout, check=False)
    if proc.returncode != 0 or not out.is_file():
        tail = (log_dir / "worker.log").read_text(errors="replace")[-3000:]
        raise RuntimeError(f"the two-host worker failed (exit {proc.returncode}); logs in {log_dir}:\n{tail}")
    return json.loads(out.read_text())


# ---- the worker, on the vehicle host ------------------------------------------------------------------
class DiagnosticsLog:
    """/diagnostics statuses as (wall, name, level, message), subscribed on the runner's monitor; the
    controller's plan statuses also as (wall, stamp s, v_ref, ΔCα, risk_held) in ``plans``."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, str, int, str]] = []
        self.plans: list[tuple[float, float, float, float, float]] = []

    def attach(self, mon) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from dpm_ros.nodes import diagnostics

        def cb(msg) -> None:
            now = time.monotonic()
            for st in msg.status:
                self.rows.append((now, st.name, int.from_bytes(st.level, "little") if isinstance(st.level, bytes)
                                  else int(st.level), st.message))
                vals = {kv.key: kv.value for kv in st.values}
                if "smppi_controller" in st.name and "v_ref" in vals:
                    t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                    self.plans.append((now, t, *(float(vals.get(k, "nan")) for k in ("v_ref", "delta_c_alpha",
                                                                                      "risk_held"))))

        mon.create_subscription(DiagnosticArray, diagnostics.TOPIC, cb, diagnostics.QOS)


def _set_link(job: dict, up: bool) -> None:
    for side in ("vehicle", "planner"):
        subprocess.run(["ip", "-n", job[side]["namespace"], "link", "set", job[side]["device"], "up" if up else "down"],
                       check=True, capture_output=True, timeout=20)


def worker(job: dict) -> dict:
    """Inside the vehicle host: the graph runner with the planner nodes on the other host."""
    from dpm_ros.experiments.graph_closed_loop import run_graph_closed_loop

    run = SplitRun(**job["run"])
    log_dir = Path(job["log_dir"])
    planner_env = dds_env(job["domain"], job["vehicle"]["address"])
    prefix = ["ip", "netns", "exec", job["planner"]["namespace"]]
    diag = DiagnosticsLog()
    monitor: dict[str, Any] = {}
    cut: dict[str, float] = {}

    def on_monitor(mon) -> None:
        monitor["mon"] = mon
        diag.attach(mon)

    def link_down(mon) -> None:
        cut["t_down"] = mon.odom[-1].t_ns * 1e-9 if mon.odom else math.nan
        cut["wall_down"] = time.monotonic()
        _set_link(job, False)

        def restore() -> None:
            _set_link(job, True)
            cut["wall_up"] = time.monotonic()

        threading.Timer(run.cut_s, restore).start()

    events = ((run.cut_at, link_down),) if run.cut_at is not None else ()
    cfg = _loop_config(run, dds_env(job["domain"], job["planner"]["address"]), log_dir,
                       node_prefix={k: prefix for k in PLANNER_SIDE},
                       node_env={k: {"ROS_STATIC_PEERS": planner_env["ROS_STATIC_PEERS"]} for k in PLANNER_SIDE},
                       events=events, on_monitor=on_monitor)
    try:
        res = run_graph_closed_loop(cfg)
    finally:
        if "wall_down" in cut and "wall_up" not in cut:     # the run ended inside the cut: restore anyway
            time.sleep(max(0.0, cut["wall_down"] + run.cut_s - time.monotonic()))
            _set_link(job, True)
            cut["wall_up"] = time.monotonic()
    out = {"summary": {**summary(res), **first_plan(diag.plans)}, "csv": str(res.log.write_csv(log_dir / "drive.csv"))}
    write_timeline(log_dir / "timeline.csv", monitor.get("mon"), diag.plans, cut)
    if events:
        out["link_cut"] = link_cut_report(monitor["mon"], diag.rows, cut, run.cut_s)
        out["link_cut"].update(recovery_report(res, diag.plans, cut, out["link_cut"]))
    return out


def write_timeline(path: Path, mon, plans, cut: dict) -> None:
    """Wall-time lines of the controller's plans (stamp, v_ref, ΔCα used, held count) and the ΔCα
    estimates seen on the vehicle host, with the cut's wall times: what DPM-R did around the outage."""
    rows = [(w, "plan", t, v, d, h) for w, t, v, d, h in plans]
    if mon is not None:
        rows += [(r.wall, "estimate", r.t_ns * 1e-9, math.nan, float(getattr(r, "delta_c_alpha", math.nan)), math.nan)
                 for r in mon.records.get("cornering_stiffness", [])]
    rows += [(w, name, math.nan, math.nan, math.nan, math.nan) for name, w in
             (("link_down", cut.get("wall_down")), ("link_up", cut.get("wall_up"))) if w is not None]
    t0 = min((r[0] for r in rows), default=0.0)
    with open(path, "w") as fh:
        fh.write("wall_s,kind,stamp_s,v_ref,delta_c_alpha,risk_held\n")
        fh.writelines(f"{r[0] - t0:.3f},{r[1]},{r[2]:.2f},{r[3]:.3f},{r[4]:.1f},{r[5]:g}\n" for r in sorted(rows))


def recovery_report(res, plans, cut: dict, report: dict) -> dict[str, Any]:
    """After the link returned: how long (sim s) the drive went on in the lane, and DPM-R's v_ref
    before the cut vs after (held ΔCα: the same; a v_min fallback: the law's v_min)."""
    if "wall_up" not in cut or not res.log.rows:
        return {}
    w0, w1 = cut["wall_down"], cut["wall_up"]
    t_end = float(res.log.column("t")[-1])
    t_up = report.get("t_sim_up")
    before = [p for p in plans if p[0] < w0]
    after = [p for p in plans if p[0] >= w1]
    return {
        "sim_s_after_up": (t_end - t_up) if t_up is not None else None,
        "left_track": bool(res.left_track),
        "v_ref_before_cut": before[-1][2] if before else None,
        "v_ref_min_after_up": min((p[2] for p in after), default=None),
        "v_ref_first_after_up": after[0][2] if after else None,
        "risk_held": max((p[4] for p in plans), default=None),
    }


def link_cut_report(mon, diag_rows, cut: dict, cut_s: float) -> dict:
    """What the vehicle side saw around the cut (all times wall seconds from the link going down)."""
    from dpm_ros.graph.monitor import unique_by_stamp

    if "wall_down" not in cut:
        return {"cut": False, "why": "the drive ended before the cut"}
    w0, w1 = cut["wall_down"], cut.get("wall_up", math.inf)
    t_down = cut["t_down"]
    steer = list(mon.records["steering_cmd"])
    odom = unique_by_stamp(mon.odom)
    # from 0.3 s after the cut (a command in flight, or queued in this process's executor, is not one
    # that crossed the dead link) to the link's return
    during = [r for r in steer if w0 + 0.3 < r.wall < w1]
    after = [r for r in steer if r.wall >= w1]
    odom_t_up = [o.t_ns for o in odom if o.wall >= w1]
    t_up_ns = odom_t_up[0] if odom_t_up else None
    # commands the planner stamped with odometry from inside the outage (it had none: it was cut off)
    stamped_in_cut = [r for r in after if t_down * 1e9 + 0.2e9 < r.t_ns < (t_up_ns or 0)]
    fresh = [r for r in after if t_up_ns is not None and r.t_ns >= t_up_ns]

    def level_at(name_part: str, when: float) -> int | None:
        rows = [lev for wall, name, lev, _ in diag_rows if name_part in name and wall < when]
        return rows[-1] if rows else None

    def first(name_part: str, level: int, since: float) -> float | None:
        """Seconds from the cut to the first change to ``level`` after ``since`` (a status is re-sent
        every second unchanged: only a change counts); 0.0 when it already was at ``level`` then."""
        prev = level_at(name_part, since)
        if prev == level:
            return 0.0
        for wall, name, lev, _ in diag_rows:
            if name_part in name and wall >= since:
                if lev == level and prev != level:
                    return wall - w0
                prev = lev
        return None

    v_cut = next((o.vx for o in odom if o.wall >= w0), math.nan)
    v_min = min((o.vx for o in odom if w0 <= o.wall <= w1 + 1.0), default=math.nan)
    return {
        "cut": True, "down_s": (w1 - w0) if math.isfinite(w1) else None, "t_sim_down": t_down,
        "t_sim_up": t_up_ns * 1e-9 if t_up_ns is not None else None,
        "commands_received_during_cut": len(during),
        "commands_stamped_inside_cut": len(stamped_in_cut),
        "pi_level_at_cut": level_at("pi_controller", w0),              # 0 OK, 1 WARN (already stale)
        "pi_safe_stop_after_s": first("pi_controller", 1, w0),        # WARN: v_des stale, safe stop
        "sim_failsafe_after_s": first("vehicle_simulator", 1, w0),    # WARN: stale steering
        "pi_back_ok_after_s": first("pi_controller", 0, w1),
        "speed_at_cut": v_cut, "min_speed_in_cut": v_min,
        "first_fresh_command_after_up_s": (fresh[0].wall - w1) if fresh else None,
        "fresh_commands_after_up": len(fresh),
    }


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m dpm_ros.experiments.multihost JOB.json RESULT.json", file=sys.stderr)
        return 2
    job = json.loads(Path(argv[0]).read_text())
    res = worker(job)
    Path(argv[1]).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
