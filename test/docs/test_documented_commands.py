"""Docs that run: every command in the fenced code blocks of README.md and msg_docs/*.md is executed.

``doc_commands.documented()`` extracts them (``dpm-ros``, node executables, ``ros2``, ``colcon``,
``make``; continuations joined, comments stripped).  ``WAYS`` says how each one runs here: the
documented argv with the substitutions listed (``subs``: documented words -> the words run instead,
``add``: words appended), the way a user runs it — the console script of this venv on ``PATH``, in
a subprocess with a timeout, its working directory a fresh folder per documentation file that looks
like the repository root (``config/`` linked) — and each must exit as stated with no Traceback.  Only
what cannot run on this machine is ``run=""``, with the reason; ``run="elsewhere"`` names the test that
runs a marked block of a doc as written (the README's byov block: test/external/test_byov_readme.py).  ``test_every_documented_command_is_covered``
fails for a documented command without an entry, and for a substitution that drops a documented flag.

Groups: ``simple`` (one command each), ``train`` (collect -> train -> evaluate on the shipped sample
bags), ``byo`` (``up --external``; our simulator stands in for yours), ``bags``
(recorders stopped by SIGINT around the documented ``vehicle_simulator``, then info/play/repair
and msg_docs/bags.md's python block on what they recorded), ``make``.
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from doc_commands import ROOT, DocCommand, documented, flags

SAMPLE = ROOT / "bags" / "sample"
BIN = Path(sys.prefix) / "bin"
HERE = Path(__file__).relative_to(ROOT)


@dataclass(frozen=True)
class Way:
    run: str                                   # the group that runs it; "" = not run on this machine
    why: str = ""                              # reason for the substitutions, or for not running it
    subs: tuple[tuple[str, str], ...] = ()     # (documented words, words run instead), applied in order
    add: tuple[str, ...] = ()                  # words appended
    env: tuple[tuple[str, str], ...] = ()      # extra environment of the run
    ok: tuple[int, ...] = (0,)                 # accepted exit codes
    expect: str = ""                           # text its output must contain
    makes: tuple[str, ...] = ()                # files it must leave (relative to its working directory)
    timeout: float = 240.0
    where: str = ""                            # run="elsewhere": the test file that runs it
    block: str = ""                            # ... the <!-- NAME:begin/end --> block of the doc it runs


# ---- the settings that keep closed-loop runs short on two shared cores ------------------------------
#: torch.compile of the controller takes minutes here; a tiny sample count and horizon keep a step cheap
FAST_SET = ("--set", "samples=16", "--set", "horizon=5", "--set", "compile=false")
#: the same for `up`, whose --set names the node
FAST_UP = ("--set", "smppi_controller.samples=16", "--set", "smppi_controller.horizon=5",
           "--set", "smppi_controller.compile=false")
BENCH_SMALL = ("--T", "5", "--iters", "1", "--latency-K", "0", "--eager", "--no-peer")
WHY_BENCH = ("K 16, T 5, one timed iteration; --eager: torch.compile takes minutes here; --no-peer: pytorch_mppi is the "
             "[bench] extra, not in [test]; --latency-K 0: no lockstep graph")
WHY_FAST = "one lap, samples 16, horizon 5, eager (the car may leave the track: that ends the run, still exit 0)"
NO_ROS2 = "no ros2cli on this machine (rclpy from PyPI wheels); "

WHY_TWO_HOSTS = ('one host of a two-host deployment, running until stopped; test/graph/t'
                 'est_multihost.py starts these executables with these parameter files on two network namespaces (root) and drives the circle')

WAYS: dict[str, Way] = {
    # README: entry points
    "dpm-ros --help": Way("simple", expect="usage: dpm-ros"),
    "dpm-ros sim --track six_corner --corner-mu 0.45,0.55,0.65,0.75,0.85,0.95 --profile demo --plot sim.png":
        Way("simple", "as documented (in-process, seconds)", expect="plot: sim.png", makes=("sim.png",)),
    "dpm-ros profile-drive --profile demo":
        Way("simple", "1 s of the profile over the graph", add=("--duration", "1"), expect="bit-identical",
            makes=("runs/profile/drive.csv", "runs/profile/drive.png")),
    "dpm-ros bench sim --json bench_sim.json":
        Way("simple", "1 simulated second in-process and over the graph",
            add=("--seconds", "1", "--graph-seconds", "1"), expect="graph (lockstep)", makes=("bench_sim.json",)),
    "dpm-ros bench controller --K 256,1024,2048 --json bench_ctrl.json":
        Way("simple", WHY_BENCH, subs=(("--K 256,1024,2048", "--K 16"),), add=BENCH_SMALL, makes=("bench_ctrl.json",)),
    "dpm-ros bench controller --json ctrl.json":
        Way("simple", WHY_BENCH, add=("--K", "16", *BENCH_SMALL), makes=("ctrl.json",)),
    "dpm-ros bench faults --json results/faults/faults.json --report results/faults/README.md":
        Way("simple", "the node-start group only (the whole report takes ~15 min; its cases are tests too)",
            add=("--group", "nodes", "--only", "pi_controller"), expect="cases pass",
            makes=("results/faults/faults.json", "results/faults/README.md"), timeout=300.0),
    "dpm-ros bench faults --group files,nodes --only model":
        Way("simple", "as documented (hostile model files through the nodes and evaluate)", expect="cases pass",
            timeout=400.0),
    "dpm-ros bench realtime-load --json results/bench/realtime_load.json":
        Way("simple", "4-s windows, no laps, one busy process, a tiny eager controller (compiling the K ladder takes "
            "minutes here); test/experiments/test_realtime_load.py checks its figures",
            add=("--seconds", "4", "--settle", "2", "--laps", "0", "--hog-max-seconds", "6", "--hog-procs", "1",
                 "--set", "smppi_controller.compile=false", "--set", "smppi_controller.samples=32",
                 "--set", "smppi_controller.samples_min=8", "--set", "smppi_controller.horizon=10"),
            expect="realtime-load: checks", makes=("results/bench/realtime_load.json",), timeout=600.0),
    "dpm-ros bench startup --json results/bench/startup.json":
        Way("simple", "torch.compile disabled (the real first compile takes minutes here): two node starts, the "
            "second finds the first's cache marker", add=("--next-starts", "1"),
            env=(("TORCH_COMPILE_DISABLE", "1"),), expect="cache hit", makes=("results/bench/startup.json",),
            timeout=300.0),
    # README: an hour under load (issue [M]); exit 1 is a failed pass line, which a loaded machine may give
    "dpm-ros bench soak --minutes 60 --json results/soak/soak_lockstep.json":
        Way("simple", "half a minute, fast controller settings (test/soak/test_soak_long.py runs 2 minutes)",
            subs=(("--minutes 60", "--minutes 0.5"),), add=("--sample-s", "5", *FAST_UP), ok=(0, 1),
            expect="messages: published", makes=("results/soak/soak_lockstep.json", "results/soak/soak_lockstep.png"),
            timeout=900.0),
    "dpm-ros bench soak --minutes 60 --mode realtime --json results/soak/soak_realtime.json":
        Way("simple", "half a minute, fast controller settings", subs=(("--minutes 60", "--minutes 0.5"),),
            add=("--sample-s", "5", *FAST_UP), ok=(0, 1), expect="messages: published",
            makes=("results/soak/soak_realtime.json", "results/soak/soak_realtime.png"), timeout=900.0),
    "dpm-ros bench recorder --json results/soak/recorder.json":
        Way("simple", "3 s at the stated rates, no step-up runs", add=("--seconds", "3", "--steps", ""), ok=(0, 1),
            expect="recorder at the stated rates", makes=("results/soak/recorder.json",), timeout=600.0),
    "dpm-ros bench recorder --seconds 30 --json results/soak/recorder_30s.json":
        Way("simple", "3 s at the stated rates, one 2-s step-up run",
            subs=(("--seconds 30", "--seconds 3"),), add=("--steps", "2", "--step-seconds", "2"), ok=(0, 1),
            expect="limit:", makes=("results/soak/recorder_30s.json",), timeout=600.0),
    ("dpm-ros bench soak-plot results/soak/soak_lockstep.json results/soak/soak_realtime.json "
     "--out results/soak/soak_60min.png --table results/soak/soak_60min.md"):
        Way("simple", "re-plots the committed soak results (read from the repository, written to the work folder)",
            subs=(("results/soak/soak_lockstep.json", str(ROOT / "results/soak/soak_lockstep.json")),
                  ("results/soak/soak_realtime.json", str(ROOT / "results/soak/soak_realtime.json"))),
            makes=("results/soak/soak_60min.png", "results/soak/soak_60min.md"), timeout=240.0),
    "dpm-ros up":
        Way("simple", "lockstep, 2 s simulated, fast controller settings (realtime until Ctrl-C otherwise)",
            add=("--mode", "lockstep", "--duration", "2", *FAST_UP), expect="up: exit codes"),
    "dpm-ros up --controller dpmr --mu 0.45":
        Way("simple", "lockstep, 2 s simulated, fast controller settings",
            add=("--mode", "lockstep", "--duration", "2", *FAST_UP), expect="up: exit codes"),
    "dpm-ros demo":
        Way("simple", "one lap, K 32, torch.compile off (minutes here); exit 1 is the documented 'laps not completed'",
            add=("--laps", "1", "--samples", "32"), env=(("TORCH_COMPILE_DISABLE", "1"),), ok=(0, 1),
            expect="laps completed:", makes=("runs/demo/drive.csv", "runs/demo/trajectory.png", "runs/demo/bag/metadata.yaml"),
            timeout=480.0),
    "dpm-ros experiment circular --in-process":
        Way("simple", "DPM-R at μ 0.5 only; " + WHY_FAST, add=("--controllers", "dpmr", "--mu", "0.5", "--laps", "1", *FAST_SET),
            makes=("results/circular/results.json", "results/circular/README.md")),
    "dpm-ros experiment racetrack":
        Way("simple", "DPM only; " + WHY_FAST, add=("--controllers", "dpm", "--laps", "1", *FAST_SET),
            makes=("results/racetrack/results.json", "results/racetrack/README.md")),
    "dpm-ros experiment racetrack --track racetrack_790_tight --out results/racetrack_tight":
        Way("simple", "DPM only; " + WHY_FAST, add=("--controllers", "dpm", "--laps", "1", *FAST_SET),
            makes=("results/racetrack_tight/results.json",)),
    "dpm-ros experiment circular --in-process --controllers oracle --laps 10 --jobs 2 --out results/circular_oracle":
        Way("simple", "two μ levels (so --jobs 2 runs the process pool); " + WHY_FAST,
            subs=(("--laps 10", "--laps 1"),), add=("--mu", "0.5,0.6", *FAST_SET),
            makes=("results/circular_oracle/results.json",)),
    "dpm-ros experiment racetrack --in-process --controllers oracle --laps 10 --out results/racetrack_oracle":
        Way("simple", WHY_FAST, subs=(("--laps 10", "--laps 1"),), add=FAST_SET, makes=("results/racetrack_oracle/results.json",)),
    # msg_docs/deploying.md (issue [H])
    "vehicle_simulator --ros-args --params-file $VIRTUAL_ENV/share/dpm_ros/config/vehicle_simulator.yaml -p mode:=realtime":
        Way("", WHY_TWO_HOSTS),
    "pi_controller --ros-args --params-file $VIRTUAL_ENV/share/dpm_ros/config/pi_controller.yaml -p trigger:=odom":
        Way("", WHY_TWO_HOSTS),
    "dpm_estimator --ros-args --params-file $VIRTUAL_ENV/share/dpm_ros/config/dpm_estimator.yaml":
        Way("", WHY_TWO_HOSTS),
    "smppi_controller --ros-args --params-file $VIRTUAL_ENV/share/dpm_ros/config/smppi_controller.yaml -p risk_aware:=true -p trigger:=timer":
        Way("", WHY_TWO_HOSTS),
    "ros2 security create_keystore ~/dpm_keys":
        Way("", NO_ROS2 + "sros2 is not on PyPI; test/graph/test_sros2_policy.py checks the policy file it reads"),
    "ros2 security create_enclave ~/dpm_keys /dpm_ros/$node":
        Way("", NO_ROS2 + "sros2 is not on PyPI; test/graph/test_sros2_policy.py checks the enclave names of the policy"),
    "ros2 security create_permission ~/dpm_keys /dpm_ros/$node config/sros2/dpm_ros.policy.xml":
        Way("", NO_ROS2 + "sros2 is not on PyPI; test/graph/test_sros2_policy.py checks this policy file"),
    "vehicle_simulator --ros-args --enclave /dpm_ros/vehicle_simulator --params-file ...":
        Way("", "needs the keystore made by the sros2 commands above (a full ROS install); '...' stands for the params file"),
    # README: installing
    "vehicle_simulator --ros-args --params-file $VIRTUAL_ENV/share/dpm_ros/config/vehicle_simulator.yaml":
        Way("bags", "$VIRTUAL_ENV is this venv; realtime until SIGINT, the topic source of the bag recordings"),
    "colcon build --packages-select dpm_ros":
        Way("", "a ROS workspace build; test/install/test_colcon_build.py runs colcon (PyPI colcon-ros) on the package"),
    "ros2 run dpm_ros vehicle_simulator --ros-args --params-file install/dpm_ros/share/dpm_ros/config/vehicle_simulator.yaml":
        Way("", NO_ROS2 + "test/install/test_colcon_build.py checks what `ros2 run` would find in install/; "
            "the same executable and params file run in the bags group"),
    # README: training data, models
    "dpm-ros collect --out bags/train --minutes 70 --seed 0":
        Way("train", "70 simulated minutes: the plan only (a real, short collect is the validation line)",
            add=("--dry-run",), expect="70.0 simulated minutes"),
    "dpm-ros collect --validation --out bags/validation":
        Way("train", "one episode of 6 s", add=("--minutes", "0.2", "--max-episodes", "1"),
            makes=("bags/validation/campaign.yaml",)),
    "dpm-ros collect --out /tmp/plan --dry-run":
        Way("train", "into the test's folder", subs=(("/tmp/plan", "plan"),), expect="collect:"),
    "dpm-ros train --model dpm --data bags/train --out models/dpm.pt":
        Way("train", "bags/train = the shipped sample bags; one epoch", add=("--epochs", "1"),
            makes=("models/dpm.pt", "models/dpm.json")),
    "dpm-ros train --model ffnn,dpm --data bags/train --out models/runs --seeds 0,1,2":
        Way("train", "one seed, one epoch", subs=(("--seeds 0,1,2", "--seeds 0"),), add=("--epochs", "1"),
            makes=("models/runs/ffnn_seed0.pt", "models/runs/dpm_seed0.pt", "models/runs/learning_curves.png")),
    "dpm-ros train --model dpm --tire-model friction_scaled --label dpm_fs --data bags/train --out models/runs":
        Way("train", "one epoch", add=("--epochs", "1"), makes=("models/runs/dpm_fs_seed0.pt",)),
    "dpm-ros evaluate --models models/runs/*.pt --test bags/train --validation bags/validation --out results/estimation":
        Way("train", "as documented, on the three models and the bags above",
            makes=("results/estimation/results.json", "results/estimation/README.md")),
    "make models":
        Way("make", "hours (70 min of data, 12 trainings): make's own dry run, each dpm-ros line of the recipe parsed by "
            "dpm-ros's argument parser; collect, train and evaluate themselves run in the train group",
            subs=(("make models", "make -n models"),)),
    # README: closed loop
    "ros2 launch dpm_ros drive.launch.py controller:=dpmr mu:=0.45":
        Way("", NO_ROS2 + "test/install/test_launch_files.py checks the launch file; `dpm-ros up --controller dpmr "
            "--mu 0.45` starts the same graph here"),
    # README: bring your own vehicle -- the byov block, run by its own test against an independent simulator
    **{t: Way("elsewhere", "the README's byov block: test/external/test_byov_readme.py parses it from the README and "
              "runs each line against test/external/toy_simulator.py (shorter durations, fewer epochs)",
              where="test/external/test_byov_readme.py", block="byov")
       for t in ("dpm-ros collect --external --interface my_sim.yaml --surface dry --out bags/my_car_dry --minutes 20",
                 "dpm-ros collect --external --interface my_sim.yaml --surface wet --out bags/my_car_wet --minutes 20",
                 "dpm-ros train --model dpm --data bags/my_car_dry bags/my_car_wet --vehicle my_car.yaml "
                 "--out models/my_car/dpm.pt",
                 "dpm-ros calibrate --model models/my_car/dpm.pt --data bags/my_car_dry",
                 "dpm-ros up --external --interface my_sim.yaml --model models/my_car/dpm.pt --controller dpmr "
                 "--track my_track.yaml --set smppi_controller.samples=1024 --duration 120 --report runs/my_car/report.json")},
    # msg_docs/driving_your_own_simulator.md (our vehicle_simulator, realtime with /clock, stands in for yours)
    "dpm-ros up --external --interface my_sim.yaml --track my_track.yaml [--controller dpm] [--model models/my_dpm.pt] "
    "[--record runs/my_bag]":
        Way("byo", "every optional part given; 4 s wall, fast controller settings", add=("--duration", "4", *FAST_UP),
            expect="controller ready", makes=("runs/my_bag/metadata.yaml",)),
    "ros2 launch dpm_ros drive.launch.py external:=true interface:=/abs/my_sim.yaml track:=/abs/my_track.yaml "
    "model:=/abs/my_dpm.pt":
        Way("", NO_ROS2 + "test/install/test_launch_files.py runs the launch file's external branch with stub launch "
            "modules; `dpm-ros up --external` starts the same stack here"),
    # bags: README and msg_docs/bags.md
    "dpm-ros bag record -o bags/run1 --compression zstd -x /rosout": Way("bags", "stopped by SIGINT (Ctrl-C)"),
    "dpm-ros bag record -o bags/run1 --compression zstd": Way("bags", "stopped by SIGINT (Ctrl-C)"),
    "dpm-ros bag record -o bags/run2 /vehicle/odom /vehicle/actuators -x '/ground_truth/*'":
        Way("bags", "stopped by SIGINT (Ctrl-C)"),
    "dpm-ros bag info bags/run1": Way("bags", expect="/vehicle/odom"),
    "dpm-ros bag play bags/run1 --clock --wait-for-subscribers 1": Way("bags", "the bag_recorder line records it",
                                                                       expect="done"),
    "dpm-ros bag play bags/run1 --rate 2 --clock --wait-for-subscribers 1": Way("bags", "the bag_recorder line records it",
                                                                                 expect="done"),
    "dpm-ros bag repair bags/run1": Way("bags"),
    "bag_recorder --ros-args --params-file config/bag_recorder.yaml -p output:=bags/run3":
        Way("bags", "records the two plays, stopped by SIGINT"),
    "bag_player --ros-args --params-file config/bag_player.yaml -p bag:=bags/run3 -p publish_clock:=true":
        Way("bags", "4x the recorded rate", add=("-p", "rate:=4.0"), expect="done"),
}

#: python blocks: (doc, first line) -> the group that runs it
SNIPPETS = {("msg_docs/bags.md", "from dpm_ros.bag import BagReader, BagWriter"): "bags"}
#: msg_docs/bags.md's python block uses three names it does not define: one message of bags/run1
SNIPPET_PRELUDE = """\
from dpm_ros.bag import BagReader as _Reader
with _Reader("bags/run1") as _bag:
    _m = next(iter(_bag.messages(topics=["/vehicle/odom"])))
cdr_bytes, log_time_ns, publish_time_ns = _m.data, _m.log_time_ns, _m.publish_time_ns
"""

COMMANDS, PYTHON_BLOCKS = documented()
RAN: set[tuple[str, str]] = set()
GROUPS_RUN: set[str] = set()
TIMES: dict[str, float] = {}                   # wall seconds per command run to its end (printed at the end)


# ---- argv ------------------------------------------------------------------------------------------
def _doc_argv(cmd: DocCommand) -> list[str]:
    """The documented words; ``[--opt value]`` (optional, in usage notation) counts as given."""
    return [w.strip("[]") for w in cmd.argv if w.strip("[]")]


def runtime_argv(cmd: DocCommand, way: Way) -> list[str]:
    argv = _doc_argv(cmd)
    for old, new in way.subs:
        o, n = old.split(), new.split()
        at = next((i for i in range(len(argv) - len(o) + 1) if argv[i:i + len(o)] == o), None)
        assert at is not None, f"{cmd}: the substitution {old!r} -> {new!r} does not match"
        argv[at:at + len(o)] = n
    return argv + list(way.add)


def _lookup(doc: str, text: str) -> tuple[DocCommand, Way]:
    for c in COMMANDS:
        if c.doc == doc and c.text == text:
            return c, WAYS[text]
    pytest.fail(f"{doc} no longer documents `{text}`: update WAYS in {HERE}")


# ---- processes -------------------------------------------------------------------------------------
def _env(way: Way) -> dict[str, str]:
    env = dict(os.environ)                      # isolated by conftest: LOCALHOST, a domain of this session
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["VIRTUAL_ENV"] = sys.prefix
    env.update(dict(way.env))
    return env


def _resolve(argv: list[str], cwd: Path, env: dict[str, str]) -> list[str]:
    """As the shell does: ``$VAR`` expanded, unquoted globs matched in ``cwd``, the program from PATH."""
    import glob

    out = []
    for w in argv:
        w = re.sub(r"\$(\w+)|\$\{(\w+)\}", lambda m: env.get(m.group(1) or m.group(2), m.group(0)), w)
        if glob.has_magic(w) and not w.startswith("/"):
            hits = sorted(glob.glob(w, root_dir=cwd))
            out += hits or [w]
        else:
            out.append(w)
    exe = shutil.which(out[0], path=env["PATH"])
    assert exe, f"{out[0]} is not on PATH ({env['PATH']})"
    return [exe, *out[1:]]


def _check_output(cmd: DocCommand, way: Way, rc: int | None, out: str, cwd: Path) -> None:
    tail = out[-4000:]
    assert "Traceback" not in out, f"{cmd} printed a Traceback:\n{tail}"
    assert rc in way.ok, f"{cmd} exited {rc} (expected {way.ok}):\n{tail}"
    assert way.expect in out, f"{cmd}: no {way.expect!r} in its output:\n{tail}"
    for f in way.makes:
        assert (cwd / f).exists(), f"{cmd} did not write {f}:\n{tail}"
    RAN.add((cmd.doc, cmd.text))


def run_doc(cmd: DocCommand, cwd: Path, domain: int | None = None) -> str:
    """Run one documented command to its end; returns its output (stdout and stderr).

    ``domain``: a ROS_DOMAIN_ID of its own (still LOCALHOST), for commands run side by side."""
    way = WAYS[cmd.text]
    env = _env(way)
    if domain is not None:
        env["ROS_DOMAIN_ID"] = env["DPM_ROS_ISOLATED_DOMAIN"] = str(domain)
    argv = _resolve(runtime_argv(cmd, way), cwd, env)
    t0 = time.monotonic()
    proc = subprocess.Popen(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=way.timeout)
    except subprocess.TimeoutExpired:
        # Ctrl-C first: dpm-ros stops the nodes it started (their own process groups), so none is left
        # running on this session's domain to answer the next command's graph
        os.killpg(proc.pid, signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=45)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
        pytest.fail(f"{cmd} ran past {way.timeout:.0f} s (then stopped with SIGINT):\n{out[-4000:]}")
    TIMES[str(cmd)] = time.monotonic() - t0
    _check_output(cmd, way, proc.returncode, out, cwd)
    return out


class Background:
    """A command in its own process group, output to a file; stopped with SIGINT (Ctrl-C)."""

    def __init__(self, argv: list[str], cwd: Path, env: dict[str, str], log: Path) -> None:
        self.log = log
        with open(log, "w") as fh:
            self.proc = subprocess.Popen(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=fh,
                                         stderr=subprocess.STDOUT, start_new_session=True)

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def wait_for(self, needle: str, timeout: float = 90.0) -> None:
        deadline = time.monotonic() + timeout
        while needle not in self.text():
            assert self.proc.poll() is None, f"exited {self.proc.returncode} before {needle!r}:\n{self.text()[-4000:]}"
            assert time.monotonic() < deadline, f"no {needle!r} within {timeout:.0f} s:\n{self.text()[-4000:]}"
            time.sleep(0.1)

    def interrupt(self, timeout: float = 30.0) -> int | None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            return None

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


class DocProcess(Background):
    """A documented command started in the background (a node, a recorder)."""

    def __init__(self, cmd: DocCommand, cwd: Path) -> None:
        self.cmd, self.way, self.cwd = cmd, WAYS[cmd.text], cwd
        env = _env(self.way)
        name = "".join(ch if ch.isalnum() else "_" for ch in cmd.text)[:60]
        super().__init__(_resolve(runtime_argv(cmd, self.way), cwd, env), cwd, env, cwd / f"{name}.log")

    def stop(self) -> str:
        rc = self.interrupt()
        out = self.text()
        _check_output(self.cmd, self.way, rc, out, self.cwd)
        return out


# ---- working folders -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def workdirs(tmp_path_factory):
    """One folder per documentation file, looking like the repository root (``config/`` linked)."""
    base = tmp_path_factory.mktemp("docs")
    made: dict[str, Path] = {}

    def get(doc: str) -> Path:
        if doc not in made:
            d = base / doc.replace("/", "_").removesuffix(".md")
            d.mkdir()
            (d / "config").symlink_to(ROOT / "config")
            made[doc] = d
        return made[doc]

    return get


def _group(name: str) -> list[DocCommand]:
    seen, out = set(), []
    for c in COMMANDS:
        way = WAYS.get(c.text)
        if way and way.run == name and (c.doc, c.text) not in seen:
            seen.add((c.doc, c.text))
            out.append(c)
    return out


def _marked_lines(doc: str, block: str) -> set[int]:
    """Line numbers between ``<!-- block:begin -->`` and ``<!-- block:end -->`` of ``doc``."""
    lines, inside, out = (ROOT / doc).read_text().splitlines(), False, set()
    for i, line in enumerate(lines, 1):
        if f"<!-- {block}:begin -->" in line:
            inside = True
        elif f"<!-- {block}:end -->" in line:
            inside = False
        elif inside:
            out.add(i)
    return out


# ---- coverage --------------------------------------------------------------------------------------
def test_every_documented_command_is_covered():
    assert len(COMMANDS) > 30, "the extractor found almost no commands in README.md and msg_docs/"
    missing = [f"{c.doc}:{c.line}: `{c.text}` is not covered by {HERE} (add it to WAYS)"
               for c in COMMANDS if c.text not in WAYS]
    stale = [f"WAYS[{t!r}] is documented nowhere any more" for t in WAYS if t not in {c.text for c in COMMANDS}]
    assert not missing + stale, "\n".join(missing + stale)
    for c in COMMANDS:
        way = WAYS[c.text]
        for word in way.why.split():
            if word.startswith("test/"):
                assert (ROOT / word.rstrip(".,;:)")).is_file(), f"{c}: WAYS names {word}, which does not exist"
        if not way.run:
            assert way.why, f"{c}: not run here, but WAYS gives no reason"
            continue
        if way.run == "elsewhere":
            assert (ROOT / way.where).is_file(), f"{c}: {way.where} does not exist"
            assert f"{way.block}:begin" in (ROOT / way.where).read_text(), f"{c}: {way.where} does not read the {way.block} block"
            assert c.line in _marked_lines(c.doc, way.block), f"{c}: not inside the <!-- {way.block}:begin/end --> block"
            continue
        doc, run = _doc_argv(c), runtime_argv(c, way)
        replaced = {f for old, new in way.subs for f in flags(old.split()) if f not in new.split()}
        lost = [f for f in flags(doc) if f not in replaced and f not in run]
        assert not lost, f"{c}: the test run drops the documented flags {lost}"
        lead = list(itertools.takewhile(lambda w: not w.startswith("-"), doc))[:3]     # program, subcommands
        words = [w for w in run if not w.startswith("-")][:len(lead)]
        assert words == lead, f"{c}: the test runs {words}, not {lead}"
        if way.subs or way.add or way.env:
            assert way.why, f"{c}: WAYS changes the command but says not why"


def test_every_python_block_is_covered():
    missing = [f"{s.doc}:{s.line}: python block `{s.code.splitlines()[0]}` is not covered by {HERE} (add it to SNIPPETS)"
               for s in PYTHON_BLOCKS if (s.doc, s.code.splitlines()[0]) not in SNIPPETS]
    assert not missing, "\n".join(missing)
    assert PYTHON_BLOCKS, "msg_docs/bags.md's python block was not found"


def test_the_extractor():
    """Continuations, comments, chains, quotes and usage brackets come out as a reader means them."""
    from doc_commands import block_commands

    got = block_commands("x.md", 1, [
        "dpm-ros a --x 1 \\", "    --y 2     # a comment", "# dpm-ros not-a-command", "cd ws && colcon build  # c",
        "dpm-ros bag record -x '/g/*' # '#' inside", "echo dpm-ros", "make models"])
    assert [c.text for c in got] == ["dpm-ros a --x 1 --y 2", "colcon build", "dpm-ros bag record -x '/g/*'",
                                     "make models"]
    assert got[0].line == 1 and got[1].line == 4 and got[2].argv[-1] == "/g/*"
    w = Way("x", subs=(("--minutes 70", "--minutes 0.2"),), add=("--dry-run",))
    c = DocCommand("x.md", 1, "dpm-ros collect --minutes 70 [--seed 0]")
    assert runtime_argv(c, w) == ["dpm-ros", "collect", "--minutes", "0.2", "--seed", "0", "--dry-run"]


# ---- the groups ------------------------------------------------------------------------------------
def _slug(c: DocCommand) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in f"{Path(c.doc).stem} {c.text}")[:90]


#: simple commands run two at a time (two cores), each in a folder and on a DDS domain of its own
SIMPLE_JOBS = 2


@pytest.fixture(scope="module")
def simple_runs(request, tmp_path_factory):
    """The selected simple commands, started in a pool at the first one's test; their futures by command."""
    from concurrent.futures import ThreadPoolExecutor

    from dpm_ros.graph.env import pick_domain_id

    selected = [item.callspec.params["cmd"] for item in request.session.items
                if getattr(item, "originalname", "") == "test_simple" and item.module is request.module]
    base = tmp_path_factory.mktemp("simple")
    own = int(os.environ["ROS_DOMAIN_ID"])
    domains = []
    for k in range(SIMPLE_JOBS):
        d = pick_domain_id(seed=own + 1 + 7 * k)
        while d == own or d in domains:
            d = pick_domain_id(seed=d + 1)
        domains.append(d)
    free = list(domains)

    def job(c: DocCommand) -> str:
        domain = free.pop()
        try:
            cwd = base / _slug(c)
            cwd.mkdir()
            (cwd / "config").symlink_to(ROOT / "config")
            return run_doc(c, cwd, domain=domain)
        finally:
            free.append(domain)

    pool = ThreadPoolExecutor(max_workers=SIMPLE_JOBS)
    futures = {(c.doc, c.text): pool.submit(job, c) for c in selected}
    yield futures
    pool.shutdown(wait=True, cancel_futures=True)


@pytest.mark.long
@pytest.mark.parametrize("cmd", _group("simple"), ids=_slug)
def test_simple(cmd, simple_runs):
    simple_runs[(cmd.doc, cmd.text)].result()
    GROUPS_RUN.add("simple")


@pytest.mark.long
def test_train_group(workdirs):
    """collect (plan, one short real episode) -> train (the sample bags as bags/train) -> evaluate."""
    cmds = _group("train")
    for doc in {c.doc for c in cmds}:
        shutil.copytree(SAMPLE, workdirs(doc) / "bags" / "train")
    for c in cmds:
        run_doc(c, workdirs(c.doc))
    GROUPS_RUN.add("train")


@pytest.mark.long
def test_external_simulator_group(workdirs):
    """msg_docs' `up --external` with every option, our simulator standing in for yours (realtime,
    /clock, the default topics of a copied config/interface.yaml); the recording holds its odometry."""
    cmds = _group("byo")
    sim = None
    try:
        for c in cmds:
            d = workdirs(c.doc)
            shutil.copy(ROOT / "config" / "interface.yaml", d / "my_sim.yaml")
            shutil.copy(ROOT / "config" / "tracks" / "circle.yaml", d / "my_track.yaml")
            (d / "models").mkdir(exist_ok=True)
            shutil.copy(ROOT / "dpm_ros" / "models" / "default" / "dpm.pt", d / "models" / "my_dpm.pt")
            if sim is None:
                env = _env(Way("byo"))
                sim = Background(_resolve(["vehicle_simulator", "--ros-args", "--params-file",
                                           "config/vehicle_simulator.yaml", "-p", "track:=circle"], d, env),
                                 d, env, d / "stand_in_simulator.log")
                sim.wait_for("realtime at")
            run_doc(c, d)
            if "--record" in _doc_argv(c):
                from dpm_ros.bag import BagReader

                with BagReader(d / "runs" / "my_bag") as bag:
                    n = sum(1 for _ in bag.messages(topics=["/vehicle/odom"]))
                assert n > 0, f"{c}: the recording holds no odometry of the stand-in simulator"
    finally:
        if sim is not None:
            rc = sim.interrupt()
            assert rc == 0, sim.text()[-3000:]
    GROUPS_RUN.add("byo")


@pytest.mark.long
def test_bags_group(workdirs):
    """Recorders (SIGINT-stopped) around the documented vehicle_simulator; info, play (recorded by
    bag_recorder), bag_player, repair; msg_docs/bags.md's python block on bags/run1."""
    R, B = "README.md", "msg_docs/bags.md"
    sim_cmd = "vehicle_simulator --ros-args --params-file $VIRTUAL_ENV/share/dpm_ros/config/vehicle_simulator.yaml"
    params = Path(sys.prefix) / "share" / "dpm_ros" / "config" / "vehicle_simulator.yaml"
    assert params.is_file(), (f"README's `{sim_cmd}` needs {params}: installing (make install / pip install -e .) "
                              "puts share/dpm_ros there")
    started: list[Background] = []

    def start(doc: str, text: str, ready: str) -> DocProcess:
        c, _ = _lookup(doc, text)
        p = DocProcess(c, workdirs(doc))
        started.append(p)
        p.wait_for(ready)
        return p

    try:
        sim = start(R, sim_cmd, "realtime at")
        recs = [start(R, "dpm-ros bag record -o bags/run1 --compression zstd -x /rosout", "subscribed to /vehicle/odom"),
                start(B, "dpm-ros bag record -o bags/run1 --compression zstd", "subscribed to /vehicle/odom"),
                start(B, "dpm-ros bag record -o bags/run2 /vehicle/odom /vehicle/actuators -x '/ground_truth/*'",
                      "subscribed to /vehicle/odom")]
        time.sleep(3.0)                                         # 30 odometry messages at 10 Hz
        for r in recs:
            assert "every received message was written" in r.stop()
        sim.stop()
        from dpm_ros.bag import BagReader

        with BagReader(workdirs(B) / "bags" / "run2") as bag:
            assert set(bag.topics()) == {"/vehicle/odom", "/vehicle/actuators"}
        for doc in (R, B):
            with BagReader(workdirs(doc) / "bags" / "run1") as bag:
                topics = bag.topics()
                assert topics["/vehicle/odom"].message_count >= 10 and ("/rosout" in topics) == (doc == B)
            run_doc(_lookup(doc, "dpm-ros bag info bags/run1")[0], workdirs(doc))
        rec3 = start(B, "bag_recorder --ros-args --params-file config/bag_recorder.yaml -p output:=bags/run3",
                     "recording all topics")
        run_doc(_lookup(R, "dpm-ros bag play bags/run1 --clock --wait-for-subscribers 1")[0], workdirs(R))
        run_doc(_lookup(B, "dpm-ros bag play bags/run1 --rate 2 --clock --wait-for-subscribers 1")[0], workdirs(B))
        rec3.stop()
        with BagReader(workdirs(B) / "bags" / "run3") as bag:
            assert bag.topics()["/vehicle/odom"].message_count >= 20           # both plays
        run_doc(_lookup(B, "bag_player --ros-args --params-file config/bag_player.yaml -p bag:=bags/run3 "
                           "-p publish_clock:=true")[0], workdirs(B))
        for doc in (R, B):
            run_doc(_lookup(doc, "dpm-ros bag repair bags/run1")[0], workdirs(doc))
        for s in PYTHON_BLOCKS:
            if SNIPPETS.get((s.doc, s.code.splitlines()[0])) == "bags":
                d = workdirs(s.doc)
                res = subprocess.run([sys.executable, "-c", SNIPPET_PRELUDE + s.code], cwd=d, env=_env(Way("bags")),
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=60)
                assert res.returncode == 0 and "Traceback" not in res.stdout, f"{s.doc}:{s.line}:\n{res.stdout[-3000:]}"
                assert len(res.stdout.splitlines()) >= 10, res.stdout     # one line per odometry message
                with BagReader(d / "bags" / "synthetic") as bag:
                    assert bag.topics()["/vehicle/odom"].message_count == 1
                RAN.add((s.doc, s.code.splitlines()[0]))
    finally:
        for p in started:
            p.kill()
    GROUPS_RUN.add("bags")


def test_make_group():
    """`make -n models` lists the recipe; every dpm-ros line of it parses with dpm-ros's own parser."""
    from doc_commands import split_chain

    from dpm_ros.cli.main import build_parser

    for c in _group("make"):
        way = WAYS[c.text]
        env = _env(way)
        res = subprocess.run(_resolve(runtime_argv(c, way), ROOT, env), cwd=ROOT, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, timeout=60)
        _check_output(c, way, res.returncode, res.stdout, ROOT)
        lines = res.stdout.replace("\\\n", " ").splitlines()
        parts = [p for line in lines for p in split_chain(line) if p.split()[0].endswith("/dpm-ros")]
        assert len(parts) >= 7, f"{c}: expected collect, train and evaluate lines:\n{res.stdout}"
        for p in parts:
            argv = p.split()[1:]
            try:
                build_parser().parse_args(argv)
            except SystemExit as err:
                pytest.fail(f"{c}: the recipe line `{p}` does not parse (exit {err.code})")
        for line in lines:
            if line.startswith("cp "):
                assert (ROOT / Path(line.split()[-1]).parent).is_dir(), line
    GROUPS_RUN.add("make")


@pytest.mark.long
def test_every_covered_command_ran():
    """The table's groups really run what it assigns them (after the groups above, in this session)."""
    wanted = {w.run for w in WAYS.values() if w.run and w.run != "elsewhere"}
    if not wanted <= GROUPS_RUN:
        pytest.skip(f"groups {sorted(wanted - GROUPS_RUN)} did not run in this session (run the whole file)")
    never = [str(c) for c in COMMANDS if WAYS[c.text].run not in ("", "elsewhere") and (c.doc, c.text) not in RAN]
    print("\n".join(f"{t:6.1f} s  {c}" for c, t in sorted(TIMES.items(), key=lambda kv: -kv[1])))
    never += [f"{s.doc}:{s.line}: python block" for s in PYTHON_BLOCKS if (s.doc, s.code.splitlines()[0]) not in RAN]
    assert not never, "assigned to a group that did not run them:\n" + "\n".join(never)
