"""``dpm-ros bench soak``: the closed loop for N wall minutes, as a user runs it, watched from outside.

``dpm-ros up --record BAG`` runs as a subprocess (:class:`UpProcess`) on the
race track; the clock starts with the first odometry (up starts the simulator once the controller
is ready) and after N minutes up gets SIGINT, as from Ctrl-C.  Meanwhile, every ``sample_s`` seconds: each
node's RSS, CPU share, open fds and threads (:mod:`procstat`), and the controller's cycle p50/p99
and deadline counters from ``/controller/diagnostics`` (seen by the :class:`Witness`, which also
counts the published messages).  Afterwards: the laps at each sample from the bag's odometry, the
drive's score (laps, tracking RMSE, mean speed, time out of lane), the message accounting of the
bag (:mod:`accounting`) and the pass lines (:mod:`verdict`).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dpm_ros.soak import procstat
from dpm_ros.soak.verdict import p99_drift, percentiles, rss_growth, scaled_windows

MAX_RSS_GROWTH_PCT = 5.0
MAX_P99_DRIFT_PCT = 10.0
#: [s wall] node imports + the controller's compile (or cache load: every rung of the realtime K ladder,
#: > 7 min on a loaded 2-core machine): up itself waits READY_TIMEOUT_S = 1800 s for the controller, so
#: the soak must not give up first (600 s did, while up was still waiting)
START_TIMEOUT_S = 1860.0
STOP_TIMEOUT_S = 90.0
ODOM = "/vehicle/odom"
GATE_OPEN = "lockstep: all inputs matched; running"     # vehicle_simulator's log line
WITNESS_GRACE_S = 2.0        # [s] the witness keeps reading after up exited (messages in flight)


@dataclass
class SoakConfig:
    minutes: float = 60.0
    mode: str = "lockstep"                 # lockstep | realtime
    track: str = "racetrack_790"
    controller: str = "dpmr"
    mu: float | None = None                # None: the track file's friction
    sample_s: float = 60.0
    sets: list[str] = field(default_factory=list)      # up --set NODE.PARAM=VALUE

    def __post_init__(self) -> None:
        if not self.minutes > 0:
            raise ValueError(f"--minutes must be > 0, got {self.minutes}")
        if self.mode not in ("lockstep", "realtime"):
            raise ValueError(f"--mode must be lockstep or realtime, got {self.mode!r}")
        if not self.sample_s > 0:
            raise ValueError(f"--sample-s must be > 0, got {self.sample_s}")


def _up_config(cfg: SoakConfig, folder: Path) -> Path:
    doc = {"track": cfg.track, "mu": cfg.mu, "controller": cfg.controller, "mode": cfg.mode, "duration": 0.0,
           "record": str(folder / "bag")}
    path = folder / "up.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _sample_nodes(pids: dict[str, int], last: dict[str, tuple[int, procstat.ProcSample]]) -> dict[str, dict[str, Any]]:
    """Each node now; CPU share since its previous sample (None after a respawn: a new pid)."""
    out = {}
    for label, pid in pids.items():
        s = procstat.sample(pid)
        if s is None:
            continue
        prev = last.get(label)
        share = procstat.cpu_share(prev[1], s) if prev is not None and prev[0] == pid else None
        last[label] = (pid, s)
        out[label] = {"pid": pid, "rss_mb": round(s.rss_mb, 2), "cpu_pct": None if share is None else round(share, 1),
                      "fds": s.fds, "threads": s.threads}
    return out


def _cycle_stats(cycles: list[tuple[float, dict[str, str]]]) -> dict[str, Any]:
    ms = [float(v["cycle_ms"]) for _, v in cycles if "plan_ms" in v and "cycle_ms" in v]
    p50, p99 = percentiles(ms)
    last = cycles[-1][1] if cycles else {}
    return {"cycle_p50_ms": p50, "cycle_p99_ms": p99, "cycles": len(ms),
            "deadline_misses": int(last["deadline_misses"]) if "deadline_misses" in last else None,
            "overruns": int(last["overruns"]) if "overruns" in last else None}


def _drive(bag: Path, track_name: str, wall_ns: list[int]) -> tuple[list[float], dict[str, Any] | None]:
    """Laps driven by each of ``wall_ns`` (system clock; the bag's log time is the reception time) and
    the drive's score (laps, tracking RMSE, mean speed, time out of lane), from the bag's odometry."""
    import numpy as np

    from dpm_ros.bag import BagReader
    from dpm_ros.evaluation.drive_score import laps_of, score_drive
    from dpm_ros.track import load_track

    track = load_track(track_name)
    log, stamp, x, y, vx = [], [], [], [], []
    with BagReader(bag) as reader:
        for msg in reader.messages(topics=[ODOM]):
            odom = reader.decode(msg)
            log.append(msg.log_time_ns)
            stamp.append(odom.header.stamp.sec * 1_000_000_000 + odom.header.stamp.nanosec)
            x.append(odom.pose.pose.position.x)
            y.append(odom.pose.pose.position.y)
            vx.append(odom.twist.twist.linear.x)
    ta, xa, ya = np.array(log), np.array(x), np.array(y)
    laps = []
    for w in wall_ns:
        n = int(np.searchsorted(ta, w, side="right"))
        laps.append(round(laps_of(track, xa[:n], ya[:n]), 3) if n >= 2 else 0.0)
    keep = sorted({s: i for i, s in enumerate(stamp)}.values())        # lockstep resends: one per stamp
    try:
        score = score_drive(track, [stamp[i] for i in keep], [x[i] for i in keep], [y[i] for i in keep],
                            [vx[i] for i in keep])
    except ValueError:
        score = None
    return laps, score


def run_soak(cfg: SoakConfig, folder: Path, *, progress: bool = True) -> dict[str, Any]:
    """Run the soak in ``folder`` (bag, logs, up's output, drive report); returns the result document."""
    from tqdm import tqdm

    from dpm_ros.faults.up_process import UpProcess
    from dpm_ros.graph.env import environment, session_env
    from dpm_ros.graph.stack import recorded_topics
    from dpm_ros.interface import load_interface
    from dpm_ros.soak.accounting import account
    from dpm_ros.soak.witness import Witness

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if (folder / "bag").exists():
        raise ValueError(f"{folder / 'bag'} exists already: give an empty --out folder")
    env = session_env()
    machine_start = procstat.machine()
    topics = recorded_topics(load_interface())
    up_cfg = _up_config(cfg, folder)
    # no `up --report`: its odometry reader would count towards the lockstep simulator's start gate
    # (N readers, the recorder among them by count only) and could open it before the recorder matched
    args: list[str] = []
    for s in cfg.sets:
        args += ["--set", s]
    duration = cfg.minutes * 60.0
    with environment(env):
        witness = Witness(topics, enabled=False)
    up = None
    try:
        up = UpProcess(folder, up_cfg, env=env, args=args)
        if not up.wait_for(r"started vehicle_simulator \(pid \d+\)", timeout=START_TIMEOUT_S):
            raise RuntimeError(f"up did not start the simulator within {START_TIMEOUT_S:.0f} s "
                               f"(exit {up.proc.poll()}); its output: {up.out}")
        # the witness joins once the simulator's start gate is open (lockstep) or at once (realtime: no gate)
        deadline = time.monotonic() + START_TIMEOUT_S
        sim_log = folder / "logs" / "vehicle_simulator.log"
        while cfg.mode == "lockstep" and up.proc.poll() is None and GATE_OPEN not in _text(sim_log):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the simulator's start gate did not open within {START_TIMEOUT_S:.0f} s; {sim_log}")
            time.sleep(0.05)
        witness.enable()
        # the clock starts with the first odometry the witness sees: the simulator is up and stepping
        while not witness.count(ODOM) and up.proc.poll() is None:
            if time.monotonic() > deadline:
                raise RuntimeError(f"no odometry within {START_TIMEOUT_S:.0f} s of the simulator's start; {up.out}")
            time.sleep(0.1)
        t0 = time.monotonic()
        last: dict[str, tuple[int, procstat.ProcSample]] = {}
        samples: list[dict[str, Any]] = []
        n_cycles = 0
        cpu_prev = procstat.cpu_times()      # the machine's CPU busy share over each sample interval
        early_exit = None
        bar = tqdm(total=int(duration), desc=f"soak {cfg.mode}", disable=not progress,
                   bar_format="{desc}: {n}/{total} s {bar} {elapsed}")
        next_t = 0.0
        while True:
            now = time.monotonic() - t0
            if now >= next_t or now >= duration:
                pids = {"up": up.proc.pid, **{k: v[-1] for k, v in node_pids(up.text()).items()}}
                cyc = witness.cycles_since(n_cycles)
                n_cycles += len(cyc)
                cpu_now = procstat.cpu_times()
                samples.append({"t_s": round(now, 2), "wall_ns": time.time_ns(), "nodes": _sample_nodes(pids, last),
                                **_cycle_stats(cyc), **procstat.machine(),
                                "machine_busy_pct": procstat.busy_pct(cpu_prev, cpu_now)})
                cpu_prev = cpu_now
                next_t += cfg.sample_s
            if now >= duration:
                break
            if up.proc.poll() is not None:
                early_exit = f"up exited early with status {up.proc.returncode} after {now:.0f} s"
                break
            time.sleep(min(1.0, max(0.05, min(next_t, duration) - now)))
            bar.n = int(min(now, duration))
            bar.refresh()
        bar.close()
        end_s = time.monotonic() - t0
        if up.proc.poll() is None:
            os.kill(up.proc.pid, signal.SIGINT)          # Ctrl-C: up stops its nodes, the recorder finalizes
        try:
            up_rc = up.proc.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            up_rc = None                                  # reported as "ran: up exit None"; cleanup kills it
        time.sleep(WITNESS_GRACE_S)
        seen = witness.snapshot()
        all_cycles = witness.cycles
    finally:
        if up is not None:
            up.cleanup()
        witness.close()
    bag = folder / "bag"
    messages = account(bag, seen)
    laps, drive = _drive(bag, cfg.track, [s["wall_ns"] for s in samples])
    for s, lap in zip(samples, laps):
        s["laps"] = lap
    warmup_s, window_s = scaled_windows(end_s)
    labels = sorted({k for s in samples for k in s["nodes"]})
    rss = {lab: rss_growth([(s["t_s"], s["nodes"][lab]["rss_mb"]) for s in samples if lab in s["nodes"]], warmup_s)
           for lab in labels}
    t_start = t0
    cycle_pts = [(w - t_start, float(v["cycle_ms"])) for w, v in all_cycles if "plan_ms" in v and 0 <= w - t_start <= end_s]
    drift = p99_drift(cycle_pts, end_s, window_s)
    respawned = {lab: n for lab, n in _pid_counts(up.text() if up else "").items() if n > 1}
    rss_ok = all(r["growth_pct"] is not None and r["growth_pct"] <= MAX_RSS_GROWTH_PCT for r in rss.values())
    cycle_ok = drift["drift_pct"] is not None and abs(drift["drift_pct"]) <= MAX_P99_DRIFT_PCT
    ran_ok = early_exit is None and not respawned and up_rc == 0
    last_cycle = _cycle_stats(all_cycles[-1:]) if all_cycles else {}
    return {
        "config": asdict(cfg), "folder": str(folder), "duration_s": round(end_s, 1), "sampler": procstat.source(),
        "machine_start": machine_start, "machine_end": procstat.machine(),
        "windows": {"warmup_s": warmup_s, "drift_window_s": window_s,
                    "note": "minute 5 and 10-minute windows of an hour; the same fractions of a shorter run (warm-up >= 30 s); "
                            "t = 0 at the first odometry"},
        "limits": {"max_rss_growth_pct": MAX_RSS_GROWTH_PCT, "max_p99_drift_pct": MAX_P99_DRIFT_PCT},
        "samples": samples, "rss": rss, "cycle_drift": drift,
        "cycle_all": dict(zip(("p50_ms", "p99_ms"), percentiles([c[1] for c in cycle_pts]))),
        "deadline_misses": last_cycle.get("deadline_misses"), "overruns": last_cycle.get("overruns"),
        "messages": messages, "drive": drive, "up_exit": up_rc, "early_exit": early_exit, "respawned": respawned,
        "pass": {"rss": rss_ok, "cycle_p99": cycle_ok, "messages": messages["pass"], "ran": ran_ok,
                 "all": rss_ok and cycle_ok and messages["pass"] and ran_ok},
    }


#: up's lines naming the node processes it started: "started a (pid 1), b (pid 2)", "a respawned (pid 3)"
_STARTED = re.compile(r"up: started ([^\n]*)")
_RESPAWNED = re.compile(r"up: (\w+) respawned \(pid (\d+)\)")


def node_pids(text: str) -> dict[str, list[int]]:
    """label -> every pid up started for it (respawns last), from up's output."""
    out: dict[str, list[int]] = {}
    for m in _STARTED.finditer(text):
        for label, pid in re.findall(r"(\w+) \(pid (\d+)\)", m.group(1)):
            out.setdefault(label, []).append(int(pid))
    for label, pid in _RESPAWNED.findall(text):
        out.setdefault(label, []).append(int(pid))
    return out


def _pid_counts(text: str) -> dict[str, int]:
    return {k: len(v) for k, v in node_pids(text).items()}


def _text(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


def summary_lines(res: dict[str, Any]) -> list[str]:
    """What the command prints."""
    p = res["pass"]
    lines = [f"soak {res['config']['mode']} {res['duration_s'] / 60:.1f} min on {res['config']['track']}: "
             f"{'PASS' if p['all'] else 'FAIL'} (sampler {res['sampler']}; warm-up {res['windows']['warmup_s']:.0f} s, "
             f"drift windows {res['windows']['drift_window_s']:.0f} s; {res['machine_start']['cpus']} CPUs, load "
             f"{res['machine_start']['load_avg_1_5_15']} -> {res['machine_end']['load_avg_1_5_15']})"]
    for lab, r in res["rss"].items():
        lines.append(f"  RSS {lab:18s} {r['from_mb']} -> {r['to_mb']} MB ({r['growth_pct']} %)")
    d = res["cycle_drift"]
    lines.append(f"  cycle p99 first {d['first_p99_ms']} ms, last {d['last_p99_ms']} ms ({d['drift_pct']} %); "
                 f"all p50/p99 {res['cycle_all']['p50_ms']}/{res['cycle_all']['p99_ms']} ms; deadline misses "
                 f"{res['deadline_misses']}, overruns {res['overruns']}")
    t = res["messages"]["total"]
    lines.append(f"  messages: published {t['published']}, in the bag {t['in_bag']}, after the recorder's stop "
                 f"{t['after_stop']}, lost {t['lost']}")
    for topic, row in res["messages"]["topics"].items():
        if not row["pass"]:
            lines.append(f"    {topic}: {row}")
    if res["drive"]:
        from dpm_ros.evaluation.drive_score import format_score

        lines.append(f"  drive (from the bag's odometry): {format_score(res['drive'])}")
    if res["early_exit"] or res["respawned"] or res["up_exit"] != 0:
        lines.append(f"  ran: up exit {res['up_exit']}, early exit {res['early_exit']}, respawned {res['respawned']}")
    return lines
