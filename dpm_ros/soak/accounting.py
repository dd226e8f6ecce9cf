"""Did the bag get every message published on its topics?  Exact, by publication sequence number
(no ROS): the bag's own numbers (gaps inside, numbers before its first), the recorder's stop time
and a second reader's numbers (what was published after the bag's last message, and when).

Per topic, per writer run (:mod:`dpm_ros.bag.sequence`):

* ``published`` -- the highest number either reader saw, summed over runs;
* ``in_bag`` -- messages in the bag; ``gaps`` -- numbers missing inside the bag's runs;
* ``before`` -- numbers below the bag's first (published before the recorder subscribed);
* ``after_stop`` -- numbers past the bag's last that the witness saw with a source stamp after the
  recorder began to stop (its SIGINT: published when recording was being stopped, not a loss);
* ``lost`` -- gaps + before + the rest of that tail.

A topic passes when ``lost`` is 0, i.e. ``in_bag + after_stop == published``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dpm_ros.bag.metadata import read_metadata
from dpm_ros.bag.sequence import SeqRun, SequenceTracker

STATS_KEY = "dpm_ros.recorder"   # = dpm_ros.nodes.bag_recorder.STATS_KEY (no node import in this module)


def bag_files(bag_dir: Path) -> list[Path]:
    meta = read_metadata(bag_dir)
    return [Path(bag_dir) / p for p in meta.relative_file_paths]


def recorder_stats(bag_dir: Path) -> dict[str, Any]:
    """The recorder's accounting from ``metadata.yaml`` custom_data ({} for bags of other recorders)."""
    text = read_metadata(bag_dir).custom_data.get(STATS_KEY, "")
    return json.loads(text) if text else {}


def bag_sequences(bag_dir: Path) -> dict[str, dict[str, Any]]:
    """Per topic: the runs of the MCAP records' sequence numbers (file order = reception order), the
    message count and the largest reception-to-source delay (log_time - publish_time) [ms]."""
    from mcap.reader import make_reader  # the independent reader, not ours

    out: dict[str, dict[str, Any]] = {}
    for path in bag_files(bag_dir):
        with open(path, "rb") as f:
            for _, channel, msg in make_reader(f).iter_messages(log_time_order=False):
                t = out.setdefault(channel.topic, {"tracker": SequenceTracker(), "count": 0, "max_lag_ms": 0.0})
                t["tracker"].add(msg.sequence)
                t["count"] += 1
                t["max_lag_ms"] = max(t["max_lag_ms"], (msg.log_time - msg.publish_time) * 1e-6)
    return out


def _runs(d: dict[str, Any]) -> list[SeqRun]:
    return [SeqRun(**r) for r in d["runs"]]


def account_topic(bag_runs: list[SeqRun], witness_runs: list[SeqRun], tail: list[tuple[int, int]],
                  stopped_ns: int) -> dict[str, int]:
    """The counts of the module docstring for one topic (runs matched by order)."""
    published = in_bag = gaps = before = after_stop = late_lost = 0
    late: list[float | None] = []          # [ms] how long before the stop each lost tail message was published
    n = max(len(bag_runs), len(witness_runs))
    for i in range(n):
        b = bag_runs[i] if i < len(bag_runs) else None
        w = witness_runs[i] if i < len(witness_runs) else None
        last_b = b.last if b else 0
        last_w = w.last if w else 0
        published += max(last_b, last_w)
        if b:
            in_bag += b.seen
            gaps += b.missing
            before += b.before
        if last_w > last_b:
            # the tail of this run: published after the bag's last message; when?
            stamps = {s: ts for s, ts in tail}
            for seq in range(last_b + 1, last_w + 1):
                ts = stamps.get(seq)
                if ts is not None and stopped_ns and ts > stopped_ns:
                    after_stop += 1
                else:
                    late_lost += 1
                    if len(late) < 10:
                        late.append(None if ts is None or not stopped_ns else round((stopped_ns - ts) * 1e-6, 3))
    if not bag_runs and witness_runs:
        before = 0                 # nothing recorded at all: all of it counts as the tail above
    out = {"published": published, "in_bag": in_bag, "gaps": gaps, "before": before,
           "after_stop": after_stop, "lost": gaps + before + late_lost}
    if late:
        out["lost_tail_ms_before_stop"] = late
    return out


def account(bag_dir: Path, witness: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """Every topic of the bag (and of the witness): counts, the recorder's own numbers, verdict."""
    bag = bag_sequences(bag_dir)
    stats = recorder_stats(bag_dir)
    stopped = int(stats.get("stop_requested_ns") or stats.get("stopped_ns", 0))
    rec_topics = stats.get("topics", {})
    witness = witness or {}
    topics: dict[str, Any] = {}
    for topic in sorted(set(bag) | set(witness) | set(rec_topics)):
        b = bag.get(topic)
        w = witness.get(topic)
        row = account_topic(b["tracker"].runs if b else [], _runs(w["sequence"]) if w else [],
                            w["tail"] if w else [], stopped)
        row["max_lag_ms"] = round(b["max_lag_ms"], 3) if b else None
        r = rec_topics.get(topic, {})
        row["recorder"] = {k: r.get(k) for k in ("received", "written", "lost", "max_write_ms", "max_delay_ms")}
        if w:
            row["witness_missing"] = w["sequence"]["missing"]
        row["pass"] = row["lost"] == 0 and row["in_bag"] + row["after_stop"] == row["published"]
        topics[topic] = row
    total = {k: sum(t[k] for t in topics.values()) for k in ("published", "in_bag", "after_stop", "lost")}
    return {"topics": topics, "total": total, "recorder_stopped_ns": stopped,
            "pass": bool(topics) and all(t["pass"] for t in topics.values())}
