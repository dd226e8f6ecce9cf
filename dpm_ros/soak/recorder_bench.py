"""``dpm-ros bench recorder``: how much ``bag_recorder`` records without losing or lagging.

The load (:mod:`load_publisher`, its own process): 10 topics at 100 Hz -- 8 nav_msgs/Odometry
(≈ 700 B) and 2 visualization_msgs/MarkerArray (20 LINE_STRIPs, 600 points: the controller's
rollouts, ≈ 19 kB) -- and one Odometry at 1 kHz, at the contract's state QoS (reliable, keep last
100), into a ``bag_recorder`` process (as ``up --record`` starts it: zstd chunks).  Per topic:
published (the publisher's count), received and written (the recorder's), in the bag and sequence
gaps (read back with the independent ``mcap`` reader), the largest write time and reception-to-write
delay; the recorder's CPU share over the publishing window.  The stated-rate bag is then read in
full by ``rosbags`` and ``mcap_ros2``.  The step-up runs multiply every rate; the limit is the
first multiplier where the recorder loses a message or lags (a message waited more than
``LAG_LIMIT_MS`` from reception to write), or where the publisher could not keep its rate.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dpm_ros.soak import procstat

LAG_LIMIT_MS = 1000.0       # a recorder whose queue holds a second of messages is not keeping up
RATE_KEPT = 0.98            # the publisher kept its rate when it published >= this share of the target


def load_spec(mult: float = 1.0) -> list[dict[str, Any]]:
    spec = [{"topic": f"/bench/odom_{i}", "kind": "odometry", "rate_hz": 100.0 * mult} for i in range(8)]
    spec += [{"topic": f"/bench/markers_{i}", "kind": "markers", "rate_hz": 100.0 * mult} for i in range(2)]
    spec.append({"topic": "/bench/odom_fast", "kind": "odometry", "rate_hz": 1000.0 * mult})
    return spec


@dataclass
class BenchConfig:
    seconds: float = 120.0
    steps: list[float] = field(default_factory=lambda: [2.0, 4.0, 8.0, 16.0])
    step_seconds: float = 20.0
    marker_points: int = 600
    compression: str = "zstd"
    readers: bool = True

    def __post_init__(self) -> None:
        if not self.seconds > 0 or not self.step_seconds > 0:
            raise ValueError("--seconds and --step-seconds must be > 0")
        if self.marker_points < 1:
            raise ValueError(f"--marker-points must be >= 1, got {self.marker_points}")
        if any(not m > 0 for m in self.steps):
            raise ValueError(f"--steps must be positive multipliers, got {self.steps}")


def _wait_file(path: Path, proc: subprocess.Popen, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not path.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            return path.exists()
        time.sleep(0.05)
    return True


def run_once(mult: float, seconds: float, cfg: BenchConfig, folder: Path, env: dict[str, str]) -> dict[str, Any]:
    """One run at ``mult`` times the stated rates: the counts, the recorder's CPU share, the verdict."""
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.paths import config_file
    from dpm_ros.soak.accounting import bag_sequences, recorder_stats

    folder.mkdir(parents=True, exist_ok=True)
    spec = load_spec(mult)
    (folder / "spec.json").write_text(json.dumps(spec))
    bag = folder / "bag"
    counts_path = folder / "published.json"
    with NodeGraph(env=env, log_dir=folder / "logs") as graph:
        rec = graph.start("bag_recorder", params_files=[config_file("bag_recorder.yaml")],
                          params={"output": str(bag), "compression": cfg.compression,
                                  "topics": [s["topic"] for s in spec], "discovery_period": 0.2})
        with open(folder / "publisher.out", "w") as out:
            pub = subprocess.Popen([sys.executable, "-m", "dpm_ros.soak.load_publisher", "--spec",
                                    str(folder / "spec.json"), "--seconds", str(seconds), "--marker-points",
                                    str(cfg.marker_points), "--out", str(counts_path)],
                                   env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   start_new_session=True)
        try:
            # the publisher starts publishing once the recorder matched all topics (+0.5 s); sample then
            t_wait = time.monotonic()
            a = None
            while pub.poll() is None and time.monotonic() - t_wait < 180.0:
                if _publisher_matched(folder):
                    break
                time.sleep(0.05)
            a = procstat.sample(rec.pid)
            load_start, cpu_a = procstat.machine()["load_avg_1_5_15"], procstat.cpu_times()
            peak_rss = a.rss_mb if a else 0.0
            while pub.poll() is None:
                time.sleep(0.5)
                s = procstat.sample(rec.pid)
                if s is not None:
                    peak_rss = max(peak_rss, s.rss_mb)
                    if a is not None and s.wall - a.wall <= seconds + 0.5:
                        b = s
            pub_rc = pub.wait()
            load_end, cpu_b = procstat.machine()["load_avg_1_5_15"], procstat.cpu_times()
        finally:
            if pub.poll() is None:
                os.killpg(pub.pid, signal.SIGKILL)
                pub.wait(10)
        rc = graph.stop_all(timeout=120.0).get("bag_recorder")
    if pub_rc != 0 or not counts_path.exists():
        raise RuntimeError(f"the load publisher failed (exit {pub_rc}); see {folder / 'publisher.out'}")
    published = json.loads(counts_path.read_text())
    stats = recorder_stats(bag)
    in_bag = bag_sequences(bag)
    cpu = procstat.cpu_share(a, b) if a is not None and "b" in locals() else None
    topics = {}
    for s in spec:
        t = s["topic"]
        p = published["topics"][t]
        r = stats.get("topics", {}).get(t, {})
        g = in_bag.get(t)
        topics[t] = {"kind": s["kind"], "rate_hz": s["rate_hz"], "bytes": p["bytes"], "target": p["target"],
                     "published": p["published"], "skipped_slots": p.get("skipped_slots", 0), "received": r.get("received", 0), "written": r.get("written", 0),
                     "in_bag": g["count"] if g else 0, "sequence_gaps": g["tracker"].missing if g else None,
                     "max_write_ms": r.get("max_write_ms"), "max_delay_ms": r.get("max_delay_ms")}
    lost = sum(t["published"] - t["in_bag"] for t in topics.values())
    # where: a sequence gap is a message DDS never handed to the recorder (received == written says
    # the node itself dropped nothing); received > written: the node failed to write; the rest: the tail
    gaps = sum(t["sequence_gaps"] or 0 for t in topics.values())
    unwritten = sum(t["received"] - t["written"] for t in topics.values())
    max_delay = max((t["max_delay_ms"] or 0.0) for t in topics.values())
    kept = all(t["published"] >= RATE_KEPT * t["target"] for t in topics.values())
    total = sum(t["published"] for t in topics.values())
    return {"multiplier": mult, "seconds": seconds, "recorder_exit": rc, "topics": topics,
            "published": total, "in_bag": sum(t["in_bag"] for t in topics.values()), "lost": lost,
            "lost_where": {"before_the_recorder": gaps, "in_the_recorder": unwritten, "tail": lost - gaps - unwritten},
            "skipped_slots": sum(t["skipped_slots"] for t in topics.values()),
            "msgs_per_s": round(total / seconds, 1),
            "mb_per_s": round(sum(t["published"] * t["bytes"] for t in topics.values()) / seconds / 1e6, 3),
            "recorder_cpu_pct": None if cpu is None else round(cpu, 1), "recorder_peak_rss_mb": round(peak_rss, 1),
            "max_write_ms": round(max((t["max_write_ms"] or 0.0) for t in topics.values()), 3),
            "max_delay_ms": round(max_delay, 3), "publisher_kept_rate": kept,
            "publisher_max_late_s": published["max_late_s"], "publisher_all_acked": published["all_acked"],
            "lags": max_delay > LAG_LIMIT_MS, "bag": str(bag),
            # the machine during this run (the other work on it competes with publisher and recorder)
            "load_avg_1_5_15_start": load_start, "load_avg_1_5_15_end": load_end,
            "machine_busy_pct": procstat.busy_pct(cpu_a, cpu_b)}


def _publisher_matched(folder: Path) -> bool:
    """The publisher prints nothing until it starts; the recorder's log says when it subscribed all."""
    log = folder / "logs" / "bag_recorder.log"
    try:
        return log.read_text(errors="replace").count("subscribed to ") >= len(load_spec())
    except OSError:
        return False


def check_readers(bag: Path, expected: int) -> dict[str, Any]:
    """Read every message of ``bag`` with rosbags (typestore) and mcap_ros2 (the bag's schemas)."""
    out: dict[str, Any] = {}
    try:
        from rosbags.rosbag2 import Reader
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        n = 0
        with Reader(bag) as r:
            for conn, _, raw in r.messages():
                store.deserialize_cdr(raw, conn.msgtype)
                n += 1
        out["rosbags"] = {"messages": n, "ok": n == expected}
    except Exception as err:  # noqa: BLE001 - a reader's failure is the finding
        out["rosbags"] = {"ok": False, "error": f"{type(err).__name__}: {err}"}
    try:
        from mcap_ros2.reader import read_ros2_messages

        from dpm_ros.soak.accounting import bag_files

        n = sum(1 for path in bag_files(bag) for _ in read_ros2_messages(str(path)))
        out["mcap_ros2"] = {"messages": n, "ok": n == expected}
    except Exception as err:  # noqa: BLE001
        out["mcap_ros2"] = {"ok": False, "error": f"{type(err).__name__}: {err}"}
    return out


def run_bench(cfg: BenchConfig, out: Path | None = None) -> dict[str, Any]:
    from tqdm import tqdm

    from dpm_ros.graph.env import session_env

    env = session_env()
    machine_start = procstat.machine()
    folder = Path(out) if out else Path(tempfile.mkdtemp(prefix="dpm_ros_recbench_"))
    try:
        runs = []
        plan = [(1.0, cfg.seconds), *((m, cfg.step_seconds) for m in cfg.steps)]
        for mult, seconds in tqdm(plan, desc="recorder bench", unit="run"):
            r = run_once(mult, seconds, cfg, folder / f"x{mult:g}", env)
            if mult == 1.0 and cfg.readers:
                r["readers"] = check_readers(Path(r["bag"]), r["in_bag"])
            runs.append(r)
            tqdm.write(f"x{mult:g}: {r['msgs_per_s']:.0f} msg/s published, lost {r['lost']}, recorder CPU "
                       f"{r['recorder_cpu_pct']} %, max delay {r['max_delay_ms']} ms")
        stated = runs[0]
        limit = next((r for r in runs[1:] if r["lost"] or r["lags"] or not r["publisher_kept_rate"]), None)
        readers_ok = all(v.get("ok") for v in stated.get("readers", {}).values())
        ok = stated["lost"] == 0 and not stated["lags"] and stated["publisher_kept_rate"] and readers_ok
        if limit is None:
            lim = {"multiplier": None, "why": f"not reached up to x{max([1.0, *cfg.steps]):g} "
                   f"({runs[-1]['msgs_per_s']:.0f} msg/s)"}
        else:
            why = [w for w, c in (("lost messages", limit["lost"]), ("lagged", limit["lags"]),
                                  ("the publisher could not keep the rate", not limit["publisher_kept_rate"])) if c]
            lim = {"multiplier": limit["multiplier"], "msgs_per_s": limit["msgs_per_s"], "why": ", ".join(why)}
        return {"config": asdict(cfg), "machine_start": machine_start, "machine_end": procstat.machine(),
                "lag_limit_ms": LAG_LIMIT_MS, "sampler": procstat.source(),
                "runs": runs, "limit": lim, "pass": ok}
    finally:
        if out is None:
            shutil.rmtree(folder, ignore_errors=True)


def summary_lines(res: dict[str, Any]) -> list[str]:
    s = res["runs"][0]
    lines = [f"machine: {res['machine_start']['cpus']} CPUs, load {res['machine_start']['load_avg_1_5_15']} at the "
             f"start, {res['machine_end']['load_avg_1_5_15']} at the end"]
    lines += [f"recorder at the stated rates ({s['seconds']:g} s, {s['msgs_per_s']:.0f} msg/s, {s['mb_per_s']} MB/s): "
             f"{'PASS' if res['pass'] else 'FAIL'}; published {s['published']}, in the bag {s['in_bag']}, lost "
             f"{s['lost']}; recorder CPU {s['recorder_cpu_pct']} % of a core, largest write {s['max_write_ms']} ms, "
             f"largest reception-to-write delay {s['max_delay_ms']} ms"]
    for name, v in s.get("readers", {}).items():
        lines.append(f"  {name}: {'read every message' if v.get('ok') else v}")
    for r in res["runs"][1:]:
        lines.append(f"  x{r['multiplier']:g}: {r['msgs_per_s']:.0f} msg/s, lost {r['lost']}, CPU "
                     f"{r['recorder_cpu_pct']} %, max delay {r['max_delay_ms']} ms, publisher kept rate "
                     f"{r['publisher_kept_rate']}; machine busy {r.get('machine_busy_pct')} %, load "
                     f"{r.get('load_avg_1_5_15_end')}")
    lim = res["limit"]
    lines.append(f"  limit: {'x' + format(lim['multiplier'], 'g') + ' (' + lim['why'] + ')' if lim['multiplier'] else lim['why']}")
    return lines
