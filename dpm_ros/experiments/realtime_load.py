"""The realtime graph under CPU load (issue [J] item 2): does the controller keep its deadline?

``dpm-ros bench realtime-load`` runs ``dpm-ros up`` (realtime: wall clock, 10 Hz; DPM-R on the
circle at μ 0.5 by default) as a subprocess and watches it from this process (odometry, steering
commands, ``/diagnostics``).  After ``settle`` seconds of driving it measures a **quiet** window,
then starts one busy process per core (the **hog**: a bounded busy loop with its own hard time
limit, killed by us at the end in any case) and measures a **hog** window, which lasts at least
``hog_seconds`` and until ``laps`` laps were driven inside it (at most ``hog_max_seconds``).

Per window: the controller's ticks, deadline misses and overruns (its own counters, differences
over the window), the samples K its plans used (distribution), state→command latency (odometry
arrival to the steering command with the same stamp, both seen here) p50/p99, the PI's stale-v_des
episodes (its ``stale_episodes`` on ``/diagnostics``, dpm_ros.control.staleness), and the drive
(laps, lane) from the odometry (dpm_ros.evaluation.drive_score).

The windows are cut by wall time from the first odometry; this process spins its monitor between
samples, so under the hog the observer's arrival times carry its own scheduling delay as well.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

CONTROLLER_STATUS = "smppi_controller/smppi"
PI_STATUS = "pi_controller/speed"

#: the hog: a busy loop that ends by itself after argv[1] seconds (the hard limit)
HOG_CODE = "import sys, time\nend = time.monotonic() + float(sys.argv[1])\nwhile time.monotonic() < end:\n    pass\n"


@dataclass(frozen=True)
class LoadConfig:
    seconds_quiet: float = 60.0
    seconds_hog: float = 60.0
    hog_max_seconds: float = 300.0
    laps: int = 10                     # laps to drive inside the hog window (0: just seconds_hog)
    settle: float = 10.0               # [s] driving before the quiet window (start-up from rest)
    hog_procs: int = 0                 # busy processes; 0 = one per core
    controller: str = "dpmr"
    track: str = "circle"
    mu: float = 0.5
    node_params: tuple[str, ...] = ()  # extra `up --set NODE.PARAM=VALUE`
    ready_timeout: float = 900.0       # [s] up start to the first odometry (the controller compiles first)
    precompile: bool = False           # compile the K ladder into the cache first (no ready limit)
    log_dir: Path | None = None


@dataclass
class Samples:
    """What the monitor saw, each with the wall time (time.monotonic) of its arrival."""

    odom: list = field(default_factory=list)          # (stamp ns, wall, x, y, vx)
    commands: list = field(default_factory=list)      # (stamp ns, wall)
    controller: list = field(default_factory=list)    # (wall, values dict, level, message)
    pi: list = field(default_factory=list)            # (wall, values dict, level, message)


# ---- the figures of one window (pure: tested without ROS) -------------------------------------------
def _last_before(rows: Sequence, wall: float):
    best = None
    for r in rows:
        if r[0] <= wall:
            best = r
        else:
            break
    return best


def counter_delta(rows: Sequence, key: str, t0: float, t1: float) -> int | None:
    """Growth of a cumulative counter ``key`` over [t0, t1] from statuses (wall, values, ...);
    None when the window holds no status carrying it."""
    inside = [r for r in rows if t0 <= r[0] <= t1 and key in r[1]]
    if not inside:
        return None
    before = _last_before([r for r in rows if key in r[1]], t0)
    start = int(float(before[1][key])) if before is not None else 0
    return int(float(inside[-1][1][key])) - start


def _changes(rows: Sequence, _: str, t0: float, t1: float) -> list:
    """Statuses in [t0, t1] whose plan count (sum of plans_at_<K>) differs from the previous one's:
    one per finished plan seen (a plan's last_cycle_ms is reported by the statuses after it)."""
    out, prev = [], None
    for r in rows:
        n = sum(int(float(v)) for k, v in r[1].items() if k.startswith("plans_at_"))
        if "last_cycle_ms" in r[1] and prev is not None and n != prev and t0 <= r[0] <= t1:
            out.append(r)
        if "last_cycle_ms" in r[1]:
            prev = n
    return out


def percentile(values: Sequence[float], q: float) -> float | None:
    if not values:
        return None
    import numpy as np

    return float(np.percentile(np.asarray(values, dtype=float), q))


def latencies(odom: Sequence, commands: Sequence, t0: float, t1: float) -> list[float]:
    """[s] odometry arrival → first steering command with its stamp, for odometry arriving in [t0, t1]."""
    first_cmd: dict[int, float] = {}
    for stamp, wall in commands:
        if stamp not in first_cmd or wall < first_cmd[stamp]:
            first_cmd[stamp] = wall
    seen: set[int] = set()
    out = []
    for stamp, wall, *_ in odom:
        if stamp in seen or not (t0 <= wall <= t1):
            continue
        seen.add(stamp)
        if stamp in first_cmd and first_cmd[stamp] >= wall:
            out.append(first_cmd[stamp] - wall)
    return out


def window_figures(s: Samples, t0: float, t1: float, track=None) -> dict:
    """Every figure of the window [t0, t1] (wall seconds, time.monotonic)."""
    ctl = s.controller
    ticks = counter_delta(ctl, "ticks", t0, t1)
    dm = counter_delta(ctl, "deadline_misses", t0, t1)
    ov = counter_delta(ctl, "overruns", t0, t1)
    missed = None if dm is None or ov is None else dm + ov
    # every plan, the late ones too: the policy's cumulative plans_at_<K> (timer mode); else on-time plans
    rungs = sorted({k for _, v, *_ in ctl for k in v if k.startswith("plans_at_")})
    if rungs:
        used = Counter({int(k[len("plans_at_"):]): counter_delta(ctl, k, t0, t1) or 0 for k in rungs})
    else:
        used = Counter(int(float(v["samples"])) for w, v, *_ in ctl if t0 <= w <= t1 and "plan_ms" in v and "samples" in v)
    on_time = sum(1 for w, v, *_ in ctl if t0 <= w <= t1 and "plan_ms" in v)
    # every plan's own cycle (last_cycle_ms, timer mode) once per change; else the on-time plans' cycle_ms
    cycles = [float(v["last_cycle_ms"]) for w, v, *_ in _changes(ctl, "plans", t0, t1)] or \
        [float(v["cycle_ms"]) for w, v, *_ in ctl if t0 <= w <= t1 and "plan_ms" in v and "cycle_ms" in v]
    lat = latencies(s.odom, s.commands, t0, t1)
    stale = counter_delta(s.pi, "stale_episodes", t0, t1)
    pi_warn = sum(1 for w, v, level, *_ in s.pi if t0 <= w <= t1 and level != 0)
    out = {
        "wall_s": round(t1 - t0, 2),
        "ticks": ticks,
        "deadline_misses": dm,
        "overruns": ov,
        "missed": missed,
        "missed_pct": (round(100.0 * missed / ticks, 2) if ticks and missed is not None else None),
        "plans": sum(used.values()),
        "plans_on_time": on_time,
        "samples_used": {str(k): n for k, n in sorted(used.items(), reverse=True)},
        "samples_steps_down": counter_delta(ctl, "samples_steps_down", t0, t1),
        "samples_steps_up": counter_delta(ctl, "samples_steps_up", t0, t1),
        "cycle_ms_p50": _round(percentile(cycles, 50)),
        "cycle_ms_p99": _round(percentile(cycles, 99)),
        "state_to_command_ms_p50": _round(_ms(percentile(lat, 50))),
        "state_to_command_ms_p99": _round(_ms(percentile(lat, 99))),
        "state_to_command_n": len(lat),
        "pi_stale_v_des_episodes": stale,
        "pi_stale_warn_statuses": pi_warn,
    }
    od = [r for r in s.odom if t0 <= r[1] <= t1]
    if track is not None and len(od) >= 2:
        from dpm_ros.evaluation.drive_score import score_drive

        cmds = [(st, w) for st, w in s.commands if t0 <= w <= t1]
        sc = score_drive(track, [r[0] for r in od], [r[2] for r in od], [r[3] for r in od], [r[4] for r in od],
                         odom_wall=[r[1] for r in od], commands=cmds)
        out["drive"] = {k: sc[k] for k in ("laps", "laps_completed", "tracking_rmse_m", "mean_speed_mps",
                                           "time_out_of_lane_s", "left_lane", "deadline_misses")}
    return out


def _ms(v: float | None) -> float | None:
    return None if v is None else 1000.0 * v


def _round(v: float | None, nd: int = 2) -> float | None:
    return None if v is None or not math.isfinite(v) else round(v, nd)


# ---- the hog ---------------------------------------------------------------------------------------
class Hog:
    """``n`` busy processes, each ending by itself after ``limit_s``; :meth:`stop` kills what is left."""

    def __init__(self, n: int, limit_s: float) -> None:
        self.n, self.limit_s = int(n), float(limit_s)
        self.procs: list[subprocess.Popen] = []

    def start(self) -> None:
        for _ in range(self.n):
            self.procs.append(subprocess.Popen([sys.executable, "-c", HOG_CODE, f"{self.limit_s:.1f}"],
                                               stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                               stderr=subprocess.DEVNULL, start_new_session=True))

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            p.wait(timeout=10)
        self.procs.clear()

    def __enter__(self) -> Hog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


# ---- the run ---------------------------------------------------------------------------------------
def controller_overrides(node_params: Sequence[str]) -> dict:
    """The smppi_controller parameters among ``up --set`` items."""
    from dpm_ros.graph.overrides import parse_set

    return parse_set(list(node_params)).get("smppi_controller", {})


def precompile_ladder(overrides: dict) -> float:
    """Compile every K of the timer-mode controller's ladder into the compile cache (as its node's
    warm-up does, same settings): ``up`` then loads it within its ready timeout even where a cold
    compile of several K takes longer (a loaded machine).  Returns the seconds it took."""
    from dpm_ros.mppi.settings import anytime_policy, build_controller, load_controller_settings
    from dpm_ros.track import load_track

    v = load_controller_settings(overrides=overrides)
    t0 = time.monotonic()
    if not v["compile"]:
        return 0.0
    ctl = build_controller(v, load_track(str(v["track"])), compile_now=False)
    ctl.enable_anytime(anytime_policy(v, 0.08))
    if not ctl.enable_compile():
        raise RuntimeError("torch.compile failed: the controller will run eager")
    return time.monotonic() - t0


def up_command(cfg: LoadConfig, log_dir: Path) -> list[str]:
    cmd = [sys.executable, "-m", "dpm_ros.cli.main", "up", "--mode", "realtime", "--controller", cfg.controller,
           "--track", cfg.track, "--mu", f"{cfg.mu:g}", "--duration", "0", "--no-respawn", "--log-dir", str(log_dir)]
    for s in cfg.node_params:
        cmd += ["--set", s]
    return cmd


def _subscribe(mon, s: Samples) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile

    from dpm_ros.nodes.diagnostics import TOPIC

    def on_diag(msg: DiagnosticArray) -> None:
        wall = time.monotonic()
        for st in msg.status:
            level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
            row = (wall, {kv.key: kv.value for kv in st.values}, level, st.message)
            if st.name == CONTROLLER_STATUS:
                s.controller.append(row)
            elif st.name == PI_STATUS:
                s.pi.append(row)

    mon._j_diag_sub = mon.create_subscription(DiagnosticArray, TOPIC, on_diag, QoSProfile(depth=500))


def _drain(mon, s: Samples) -> None:
    """Move the monitor's new odometry and commands into ``s`` (its lists are cleared: bounded)."""
    od, cmd = mon.records["odom"], mon.records["steering_cmd"]
    s.odom.extend((r.t_ns, r.wall, r.x, r.y, r.vx) for r in od)
    s.commands.extend((r.t_ns, r.wall) for r in cmd)
    od.clear()
    cmd.clear()


def run_realtime_load(cfg: LoadConfig, progress: bool = True) -> dict:
    """The whole benchmark (see the module docstring); returns the figures as a dict."""
    from dpm_ros.graph.env import environment, session_env
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.track import load_track

    track = load_track(cfg.track, mu=cfg.mu)
    n_hog = cfg.hog_procs or (os.cpu_count() or 1)
    env = session_env()
    log_dir = Path(cfg.log_dir or tempfile.mkdtemp(prefix="dpm_ros_rtload_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    s = Samples()
    marks: dict[str, float] = {}
    if cfg.precompile:
        import json

        _say(progress, "realtime-load: compiling the controller's K ladder into the compile cache first ...")
        code = ("import json, sys; from dpm_ros.experiments.realtime_load import precompile_ladder; "
                "print('precompiled in %.0f s' % precompile_ladder(json.loads(sys.argv[1])))")
        r = subprocess.run([sys.executable, "-c", code, json.dumps(controller_overrides(cfg.node_params))], env=env,
                           stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=cfg.ready_timeout)
        if r.returncode != 0:
            raise RuntimeError("precompiling the K ladder failed: " + (r.stderr.strip().splitlines() or ["?"])[-1])
        _say(progress, "realtime-load: " + r.stdout.strip().splitlines()[-1])
    load = {"before": round(os.getloadavg()[0], 2)}
    up_log = open(log_dir / "up.out", "w")
    up = subprocess.Popen(up_command(cfg, log_dir), env=env, stdout=up_log, stderr=subprocess.STDOUT,
                          stdin=subprocess.DEVNULL, start_new_session=True)
    hog = Hog(n_hog, cfg.hog_max_seconds + 30.0)
    try:
        with environment(env), GraphMonitor(topics=("odom", "steering_cmd", "controller_status")) as mon:
            _subscribe(mon, s)
            t_start = time.monotonic()

            def alive() -> None:
                if up.poll() is not None:
                    raise RuntimeError(f"dpm-ros up exited {up.returncode}; its output: {log_dir / 'up.out'}")

            while not mon.records["odom"]:
                alive()
                if time.monotonic() - t_start > cfg.ready_timeout:
                    raise RuntimeError(f"no odometry within {cfg.ready_timeout:.0f} s of starting up; logs in {log_dir}")
                mon.spin_once(0.1)
            marks["drive"] = mon.records["odom"][0].wall
            marks["quiet"] = marks["drive"] + cfg.settle
            marks["hog"] = marks["quiet"] + cfg.seconds_quiet
            _say(progress, f"realtime-load: driving (start-up {marks['drive'] - t_start:.0f} s); quiet window "
                           f"{cfg.seconds_quiet:g} s after {cfg.settle:g} s")
            while time.monotonic() < marks["hog"]:
                alive()
                mon.spin_once(0.05)
                _drain(mon, s)
            load["quiet_end"] = round(os.getloadavg()[0], 2)
            hog.start()
            _say(progress, f"realtime-load: hog on ({n_hog} busy processes); window >= {cfg.seconds_hog:g} s"
                           + (f" and {cfg.laps} laps" if cfg.laps else ""))
            t_hog = time.monotonic()
            marks["hog"] = t_hog
            last_note = last_check = t_hog
            while True:
                alive()
                mon.spin_once(0.05)
                _drain(mon, s)
                now = time.monotonic()
                if now - t_hog >= cfg.hog_max_seconds:
                    break
                if now - t_hog >= cfg.seconds_hog and now - last_check >= 1.0:    # laps: once a second
                    last_check = now
                    if not cfg.laps or _laps_since(track, s, t_hog) >= cfg.laps:
                        break
                if progress and now - last_note >= 30.0:
                    last_note = now
                    _say(progress, f"realtime-load: hog {now - t_hog:.0f} s, {_laps_since(track, s, t_hog):.2f} laps")
            marks["end"] = time.monotonic()
            ready = [r.values for r in mon.records["controller_status"]]
            load["hog_end"] = round(os.getloadavg()[0], 2)
            hog.stop()
            mon.spin_for(0.3)
            _drain(mon, s)
    finally:
        hog.stop()
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGINT)
            try:
                up.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(up.pid, signal.SIGKILL)
                up.wait(timeout=10)
        up_log.close()
    quiet = window_figures(s, marks["quiet"], marks["hog"], track)
    loaded = window_figures(s, marks["hog"], marks["end"], track)
    return {"quiet": quiet, "hog": loaded, "hog_procs": n_hog, "load_avg_1min": load, "log_dir": str(log_dir),
            "settings": {"controller": cfg.controller, "track": cfg.track, "mu": cfg.mu, "settle_s": cfg.settle,
                         "laps_wanted_under_hog": cfg.laps, "node_params": list(cfg.node_params)},
            "controller_ready": {k.rsplit("/", 1)[-1]: v for k, v in (ready[-1] if ready else {}).items()}}


def _laps_since(track, s: Samples, t0: float) -> float:
    import numpy as np

    from dpm_ros.evaluation.drive_score import laps_of

    od = [r for r in s.odom if r[1] >= t0]
    if len(od) < 2:
        return 0.0
    return laps_of(track, np.array([r[2] for r in od]), np.array([r[3] for r in od]))


def _say(progress: bool, text: str) -> None:
    if progress:
        print(text, flush=True)
