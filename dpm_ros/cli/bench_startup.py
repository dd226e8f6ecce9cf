"""``dpm-ros bench startup``: how long the ``smppi_controller`` node takes to be ready, first and next start.

Each start is a fresh node process (``python -m dpm_ros.nodes.smppi_controller`` with
``config/smppi_controller.yaml``, the same as ``ros2 run``).  The clock runs from spawning it to its
log line ``model step compiled: ready after ...`` (the compiled model step is warmed up and the node
joins the graph).  The first start uses an empty compile cache (a temporary ``DPM_ROS_CACHE_DIR``);
the next starts reuse it (with ``--cache-dir`` an already filled one every start loads: the next
starts alone).  Every start gets its own empty ``TMPDIR``, so nothing is found in torch's default
``/tmp/torchinductor_<user>``: the second start is what a user sees after a reboot.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import queue
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

READY = re.compile(r"model step compiled: ready after ([0-9.]+) s")
FAILED = "torch.compile failed"


def add_parser(bsub: argparse._SubParsersAction) -> None:
    s = bsub.add_parser("startup", help="smppi_controller start-up time: first start (compiles) and next starts (cache)",
                        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("--next-starts", type=int, default=2, help="starts after the first one (default 2)")
    s.add_argument("--model", default="dpm", help="the node's model parameter (default dpm)")
    s.add_argument("--timeout", type=float, default=1200.0, help="give up on a start after this many seconds")
    s.add_argument("--cache-dir", type=Path, default=None,
                   help="compile cache to use (default: a new temporary one, so the first start is cold)")
    s.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    s.set_defaults(func=run_startup)


def note_line(out: dict, line: str, now: float) -> bool:
    """Take one line of the node's log into ``out``; True once it is the ready line."""
    out.setdefault("log", []).append(line)
    first = "cache" not in out          # not the later "still compiling the model step (15 s)" lines
    if first and ("compiling the model step" in line or "loading the compiled model step" in line):
        out["compile_from_s"] = round(now, 2)
        out["cache"] = "hit" if "loading the compiled" in line else "miss"
    if FAILED in line:
        raise RuntimeError("torch.compile failed in the node:\n" + "".join(out["log"][-20:]))
    m = READY.search(line)
    if m:
        out["ready_s"] = round(now, 2)
        out["node_compile_s"] = float(m.group(1))
        return True
    return False


def start_once(env: dict[str, str], model: str, timeout: float) -> dict:
    """Spawn the node, wait for its ready line, stop it with SIGINT; the figures of this start."""
    from dpm_ros.paths import config_file

    cmd = [sys.executable, "-m", "dpm_ros.nodes.smppi_controller", "--ros-args",
           "--params-file", str(config_file("smppi_controller.yaml")), "-p", f"model:={model}"]
    lines: queue.Queue = queue.Queue()
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    reader = threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True)
    reader.start()
    out: dict = {"log": []}
    try:
        while True:
            left = timeout - (time.monotonic() - t0)
            if left <= 0:
                raise RuntimeError(f"smppi_controller not ready after {timeout:.0f} s:\n" + "".join(out["log"][-20:]))
            try:
                line = lines.get(timeout=min(left, 1.0))
            except queue.Empty:
                if proc.poll() is not None and lines.empty():
                    raise RuntimeError(f"smppi_controller exited {proc.returncode} before ready:\n"
                                       + "".join(out["log"][-20:])) from None
                continue
            if note_line(out, line, time.monotonic() - t0):
                return out
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)


def run_startup(args: argparse.Namespace) -> int:
    import torch

    from dpm_ros.graph.env import user_ros_env
    from dpm_ros.provenance import command_line, git_commit

    with tempfile.TemporaryDirectory(prefix="dpm_ros_bench_startup_") as work:
        cache = args.cache_dir or Path(work, "cache")
        runs = []
        for i in range(1 + max(0, args.next_starts)):
            tmp = Path(work, f"tmp{i}")
            tmp.mkdir()
            env = user_ros_env()
            env.update({"DPM_ROS_CACHE_DIR": str(cache), "TMPDIR": str(tmp)})
            env.pop("TORCHINDUCTOR_CACHE_DIR", None)
            load = os.getloadavg()[0]
            r = start_once(env, args.model, args.timeout)
            # a --cache-dir that is already filled: every start loads (the next starts alone, e.g. on a quieter machine)
            label = (("first start (empty cache)" if r.get("cache") == "miss" else "start 1 (cache given)") if i == 0
                     else f"start {i + 1} (cache from the first)")
            runs.append({"start": label, "ready_s": r["ready_s"], "node_compile_s": r["node_compile_s"],
                         "import_and_build_s": r.get("compile_from_s"), "cache": r.get("cache"),
                         "load_avg_1min_before": round(load, 2)})
            print(f"startup: {label}: ready after {r['ready_s']:.1f} s (model step {r['node_compile_s']:.1f} s, "
                  f"cache {r.get('cache')}; 1-min load {load:.1f})", flush=True)
    cold = runs[0]["cache"] == "miss"
    nxt = [r["ready_s"] for r in runs[1 if cold else 0:]]
    res = {
        "what": "smppi_controller start to 'model step compiled: ready' (spawn to ready line), wall seconds",
        "model": args.model, "first_start_s": runs[0]["ready_s"] if cold else None,
        "next_start_s": (round(statistics.median(nxt), 2) if nxt else None), "runs": runs,
        "torch": torch.__version__, "python": platform.python_version(), "cpus": os.cpu_count(),
        "machine": platform.machine(), "command": command_line(), "git": git_commit(),
    }
    if nxt:
        first = f"first {res['first_start_s']:.1f} s, " if cold else ""
        print(f"startup: {first}next (median of {len(nxt)}) {res['next_start_s']:.1f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=1) + "\n")
        print(f"bench: wrote {args.json}")
    return 0
