"""The README's "Bring your own vehicle" block, run as written against the independent toy simulator.

The ``dpm-ros`` lines between ``<!-- byov:begin -->`` and ``<!-- byov:end -->`` are parsed from the
README and run as subprocesses (the installed command line, as a user types them), with the
user's file names replaced by this test's files and shorter durations / fewer epochs: collect on
two surfaces (the toy at μ 1.0, then 0.5) → train on both → calibrate on the dry one → drive DPM-R
with ``--set`` on the circle (the toy started after "controller ready") → ``--report``.

The toy runs in its synchronous mode (``time_mode: lockstep``: it steps only once the commands
answering its last odometry are in; the interface says ``use_sim_time: true``, ``controller_trigger:
odom``), so the drive and its score do not depend on this machine's load, and ``--duration`` counts
the toy's seconds.  ``synchronous=False`` is the wall-clock variant (paced sim time, the
controller on its own timer), kept for ``byov_results.py --realtime``.  Bounded to a few minutes on
a 2-core machine.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
TOY = str(HERE / "toy_simulator.py")
TOY_TOPICS = {"odom": "/toy/state", "steering": "/toy/cmd/steer", "v_des": "/toy/cmd/speed"}
TOY_FRAMES = {"map": "world", "base_link": "toy_base"}
SURFACE_MU = {"dry": 1.0, "wet": 0.5}


def readme_commands() -> list[str]:
    """The ``dpm-ros`` command lines of the README's byov block (continuation lines joined)."""
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- byov:begin -->\s*```bash\n(.*?)```\s*<!-- byov:end -->", text, re.S)
    assert m, "README.md lacks the <!-- byov:begin/end --> block"
    joined = m.group(1).replace("\\\n", " ")
    return [" ".join(line.split()) for line in joined.splitlines() if line.strip().startswith("dpm-ros ")]


def write_interface(folder: Path, synchronous: bool = True) -> Path:
    """The user's interface file for the toy; ``synchronous``: the toy speaks the lockstep protocol."""
    from dpm_ros.paths import config_file

    path = folder / "my_sim.yaml"
    path.write_text(yaml.safe_dump({
        "topics": {"odom": {"name": TOY_TOPICS["odom"], "reliability": "best_effort", "depth": 10},
                   "steering_cmd": TOY_TOPICS["steering"], "v_des": TOY_TOPICS["v_des"]},
        "frames": dict(TOY_FRAMES),
        "external": {"speed_command": "v_des", "use_sim_time": True,
                     "controller_trigger": "odom" if synchronous else "timer",
                     "reset_service": "/toy_simulator/reset", "vehicle": str(config_file("vehicles/example_car.yaml"))}}))
    return path


#: [s wall] the synchronous toy's wait for an answer before it steps anyway: long enough for an
#: uncompiled plan on a loaded 2-core machine, so the drive stays independent of the load
LOCKSTEP_TIMEOUT = 10.0


def toy_params(synchronous: bool = True, time_factor: float = 4.0, **kw) -> dict:
    """The toy's parameters; synchronous: lockstep, ``time_factor`` caps its pace (0 = none)."""
    mode = {"time_mode": "lockstep", "lockstep_timeout": LOCKSTEP_TIMEOUT} if synchronous else {"time_mode": "sim"}
    return {"odom_topic": TOY_TOPICS["odom"], "steering_topic": TOY_TOPICS["steering"],
            "v_des_topic": TOY_TOPICS["v_des"], "odom_frame": TOY_FRAMES["map"], "base_frame": TOY_FRAMES["base_link"],
            "odom_reliability": "best_effort", "speed_input": "v_des", "time_factor": time_factor, **mode, **kw}


def localize(cmd: str, root: Path, iface: Path, minutes: float = 2.0, duration: float = 50.0, epochs: int = 150,
             samples: str = "256 --set smppi_controller.compile=false") -> list[str]:
    """The README line with this test's files and small durations (the default ``samples`` skips the
    controller's compile wait on a busy 2-core machine)."""
    from dpm_ros.paths import config_file

    subs = [("my_sim.yaml", str(iface)), ("my_car.yaml", str(config_file("vehicles/example_car.yaml"))),
            ("my_track.yaml", "circle"), (" bags/", f" {root}/bags/"), (" models/", f" {root}/models/"),
            (" runs/", f" {root}/runs/"), ("--minutes 20", f"--minutes {minutes:g}"),
            ("--duration 120", f"--duration {duration:g}"), ("samples=1024", f"samples={samples}")]
    for a, b in subs:
        cmd = cmd.replace(a, b)
    argv = shlex.split(cmd)[1:]
    if argv[0] == "train":
        argv += ["--epochs", str(epochs), "--cache-dir", ""]
    if argv[0] == "up":
        argv += ["--log-dir", str(root / "up_logs")]
    return argv


def dpm_ros_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("dpm-ros")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "dpm_ros.cli.main"]


def run_up_with_toy(argv: list[str], root: Path, graph, start_pose, mu: float = SURFACE_MU["dry"],
                    synchronous: bool = True, wait_s: float = 900.0) -> subprocess.CompletedProcess:
    """``dpm-ros up ...`` in a subprocess; the toy (road μ ``mu``) starts once it says "controller ready".

    Synchronous: the toy steps as fast as the graph answers (no pace cap); else sim time at 1x."""
    out = root / "up.out"
    with open(out, "w") as fh:
        proc = subprocess.Popen([*dpm_ros_cmd(), *argv], env=dict(os.environ), stdout=fh, stderr=subprocess.STDOUT,
                                text=True, start_new_session=True)
    try:
        from dpm_ros.cli.up import READY_TIMEOUT_S

        deadline = time.monotonic() + READY_TIMEOUT_S + 20   # up's own wait for the compiled controller
        while "smppi_controller ready" not in out.read_text():
            assert proc.poll() is None, out.read_text()[-3000:]
            assert time.monotonic() < deadline, out.read_text()[-3000:]
            time.sleep(0.5)
        x, y, yaw = start_pose
        toy = graph.start(TOY, label="toy_drive", params=toy_params(
            synchronous, time_factor=0.0 if synchronous else 1.0, mu=mu, x0=float(x), y0=float(y), yaw0=float(yaw)))
        proc.wait(timeout=wait_s)
        toy.stop(timeout=10.0)          # the next drive gets a toy of its own (one odometry source)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 2)
            proc.wait(timeout=60)
    return subprocess.CompletedProcess(argv, proc.returncode, out.read_text(), "")


@pytest.fixture(scope="module")
def byov(tmp_path_factory):
    """Every README command in order; returns (root, {step: CompletedProcess})."""
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.track import load_track

    root = tmp_path_factory.mktemp("byov_readme")
    iface = write_interface(root)
    results: dict[str, subprocess.CompletedProcess] = {}
    with NodeGraph(env=ROS_ENV, log_dir=root / "toy_logs") as graph:
        for cmd in readme_commands():
            argv = localize(cmd, root, iface)
            step = argv[0]
            if step == "collect":
                surface = argv[argv.index("--surface") + 1]
                toy = graph.start(TOY, label=f"toy_{surface}", params=toy_params(mu=SURFACE_MU[surface]))
                res = subprocess.run([*dpm_ros_cmd(), *argv], env=dict(os.environ), capture_output=True, text=True,
                                     timeout=600)
                toy.stop(timeout=10.0)
                step = f"collect_{surface}"
            elif step == "up":
                res = run_up_with_toy(argv, root, graph, load_track("circle").start_pose)
            else:
                res = subprocess.run([*dpm_ros_cmd(), *argv], env=dict(os.environ), capture_output=True, text=True,
                                     timeout=600)
            results[step] = res
            assert res.returncode == 0, f"{cmd}\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return root, results


def test_readme_block_is_the_workflow():
    steps = [shlex.split(c)[1] for c in readme_commands()]
    assert steps == ["collect", "collect", "train", "calibrate", "up"], steps
    up = readme_commands()[-1]
    assert "--external" in up and "--report" in up and "--set" in up and "--controller dpmr" in up


@pytest.mark.long
def test_two_surfaces_train_one_model(byov):
    root, res = byov
    for surface in ("dry", "wet"):
        manifest = yaml.safe_load((root / "bags" / f"my_car_{surface}" / "campaign.yaml").read_text())
        assert [e["name"] for e in manifest["episodes"]] == [f"000_slide_{surface}", f"001_random_{surface}"]
        assert manifest["topics"]["odom"] == TOY_TOPICS["odom"]
    assert "from 4 episodes" in res["train"].stdout
    assert (root / "models" / "my_car" / "dpm.pt").is_file()


@pytest.mark.long
def test_calibration_sits_next_to_the_model_and_the_estimator_uses_it(byov):
    root, res = byov
    cal = yaml.safe_load((root / "models" / "my_car" / "dpm.calibration.yaml").read_text())
    assert cal["quantile"] == 0.1 and cal["windows_used"] >= 50 and cal["c_alpha_threshold"] > 0
    assert cal["data"] == [f"{root}/bags/my_car_dry"] and "--surface dry" in cal["data_commands"][0]
    log = (root / "up_logs" / "dpm_estimator.log").read_text()
    assert f"C_α,th {cal['c_alpha_threshold']:g} N/rad (from {root}/models/my_car/dpm.calibration.yaml)" in log, log[-2000:]


@pytest.mark.long
def test_drive_is_scored_from_odometry(byov):
    root, res = byov
    rep = yaml.safe_load((root / "runs" / "my_car" / "report.json").read_text())
    assert "up: report" in res["up"].stdout
    assert rep["run"]["node_params"] == {"smppi_controller": {"samples": 256, "compile": False}}
    assert "SMPPI K=256" in (root / "up_logs" / "smppi_controller.log").read_text()
    assert rep["run"]["external"] is True and rep["track"] == "circle"
    # --duration 50 counts the synchronous toy's seconds: 50 s of driving, however slow the plans are here
    assert 49.0 <= rep["duration_s"] <= 56.0 and rep["odometry_messages"] >= 490, rep
    assert "--duration 50 s of the simulator's clock" in res["up"].stdout
    assert rep["laps"] >= 1.0 and not rep["left_lane"] and rep["time_out_of_lane_s"] == 0.0, rep
    assert rep["mean_speed_mps"] > 4.0 and math.isfinite(rep["tracking_rmse_m"]) and rep["tracking_rmse_m"] < 3.0
    # lockstep: the toy waits for every answer (its resends are the same period), so no period goes
    # unanswered — on wall time this depended on the load (seen: 203 of 529 at load 11 on 2 cores)
    assert rep["deadline_misses"] == 0, rep
