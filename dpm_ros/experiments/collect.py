"""The data-collection campaign over the real ROS graph: one recorded bag per episode.

For each :class:`~dpm_ros.driving.campaign.Episode`: start ``bag_recorder``, ``pi_controller`` and
``maneuver_driver``; once the recorder listens to the commands, start ``vehicle_simulator`` in
lockstep, gated on its subscribers (PI, driver, recorder) so the bag holds every step from t_0;
when the simulator stops after the episode's duration, let the recorder finalize.  The folder
gets ``<episode>/`` bags plus ``campaign.yaml`` (episode metadata and the command that made it).
Lockstep makes the recorded messages the same for a seed on any machine.
"""

from __future__ import annotations

import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import yaml

from dpm_ros.driving.campaign import Episode
from dpm_ros.paths import config_file

#: What a training bag holds: the state, the commands, the applied actuators and the ground truth.
RECORDED_TOPICS = ("/clock", "/vehicle/odom", "/vehicle/steering_cmd", "/vehicle/v_des", "/vehicle/pedal_cmd",
                   "/vehicle/actuators", "/ground_truth/front_axle_wrench", "/ground_truth/rear_axle_wrench",
                   "/ground_truth/slip_angles", "/ground_truth/wheels", "/ground_truth/vehicle_status")
COMMAND_TOPICS = ("/vehicle/steering_cmd", "/vehicle/v_des", "/vehicle/pedal_cmd")


class CollectError(RuntimeError):
    """An episode could not be recorded; the message names the node logs."""


def episode_meta(ep: Episode) -> dict:
    return {"name": ep.name, "index": ep.index, "maneuver": ep.maneuver, "track": ep.track,
            "mu": ep.mu, "corner_mu": list(ep.corner_mu) if ep.corner_mu else None,
            "duration_s": ep.duration, "seed": ep.seed, "v_max": ep.v_max,
            **({"surface": ep.surface} if ep.surface else {})}


def record_episode(ep: Episode, out_dir: Path, log_dir: Path, timeout: float = 60.0,
                   compression: str = "zstd", sensing: str = "ideal", sensing_seed: int = 0) -> Path:
    """Drive and record one episode into ``out_dir / ep.name``; returns the bag directory.

    ``sensing`` (vehicle_simulator's parameter, config/sensing.yaml): the odometry the PI, the driver
    and the bag get is the preset's (noise, bias, latency, drops) — training on what the car will
    see; the ground-truth topics stay exact.  The sensing seed is ``sensing_seed`` + the episode index."""
    from dpm_ros.graph.env import environment, session_env
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.graph.stack import recorder_follows

    bag = out_dir / ep.name
    env = session_env()     # the user's DDS settings, else an isolated local domain
    sim_params = {"mode": "lockstep", "track": ep.track, "max_duration": ep.duration,
                  "wait_for_subscribers": 3, "wait_for_all_outputs": True, "lockstep_timeout": 30.0}
    if ep.mu is not None:
        sim_params["mu"] = float(ep.mu)
    if ep.corner_mu:
        sim_params["corner_mu"] = [float(v) for v in ep.corner_mu]
    if sensing != "ideal":
        sim_params.update(sensing=str(sensing), sensing_seed=int(sensing_seed) + int(ep.index))
    driver = {"maneuver": ep.maneuver, "track": ep.track, "seed": int(ep.seed), "v_max": float(ep.v_max)}
    with environment(env), GraphMonitor(topics=()) as probe, NodeGraph(env=env, log_dir=log_dir) as graph:
        graph.guard(probe)          # a node that dies (at start or mid-episode) ends the run at once, by name
        rec = graph.start("bag_recorder", params_files=[config_file("bag_recorder.yaml")],
                          params={"output": str(bag), "topics": list(RECORDED_TOPICS), "discovery_period": 0.1,
                                  "compression": compression})
        graph.start("pi_controller", params_files=[config_file("pi_controller.yaml")])
        graph.start("maneuver_driver", params_files=[config_file("maneuver_driver.yaml")], params=driver)

        def recorder_listens() -> bool:
            # asked of the recorder's own subscriptions: the PI also reads v_des, so a subscriber
            # count alone can pass before the recorder has found the topic
            return (all(probe.count_publishers(t) >= 1 for t in COMMAND_TOPICS)
                    and recorder_follows(probe, list(COMMAND_TOPICS)))

        if not probe.spin_until(recorder_listens, timeout):
            raise CollectError(f"{ep.name}: the recorder did not subscribe to the commands; logs in {log_dir}")
        sim = graph.start("vehicle_simulator", params_files=[config_file("vehicle_simulator.yaml")],
                          params=sim_params)
        budget = timeout + 10.0 * ep.duration
        if not probe.spin_until(lambda: not sim.running(), budget):
            raise CollectError(f"{ep.name}: simulator did not finish within {budget:.0f} s; logs in {log_dir}")
        if sim.returncode != 0:
            raise CollectError(f"{ep.name}: simulator exited {sim.returncode}; logs in {log_dir}")
        probe.spin_for(0.5)  # the last answers reach the recorder
        rc = rec.stop(timeout=30.0)
        if rc != 0:
            raise CollectError(f"{ep.name}: recorder exited {rc}; logs in {log_dir}")
    return bag


def collect(episodes: Sequence[Episode], out_dir: str | Path, progress: bool = True,
            command: str | None = None, compression: str = "zstd", sensing: str = "ideal",
            sensing_seed: int = 0) -> Path:
    """Record every episode into ``out_dir`` (must be new or empty) and write ``campaign.yaml``
    (with ``sensing`` other than ideal: the preset and seed, see :func:`record_episode`)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()):
        raise CollectError(f"{out_dir} exists and is not empty; choose a new folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    import tempfile

    log_dir = Path(tempfile.mkdtemp(prefix="dpm_ros_collect_logs_"))  # node logs stay out of the data
    eps = list(episodes)
    it = eps
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(eps, desc="collect", unit="episode")
        it = bar
    t0 = time.monotonic()
    done = []
    for ep in it:
        record_episode(ep, out_dir, log_dir / ep.name, compression=compression, sensing=sensing,
                       sensing_seed=sensing_seed)
        done.append(episode_meta(ep))
        manifest = {"command": command or " ".join(shlex.quote(a) for a in sys.argv),
                    **({"sensing": sensing, "sensing_seed": int(sensing_seed)} if sensing != "ideal" else {}),
                    "episodes": done, "wall_s": round(time.monotonic() - t0, 1),
                    "simulated_s": round(sum(e["duration_s"] for e in done), 1)}
        (out_dir / "campaign.yaml").write_text(yaml.safe_dump(manifest, sort_keys=False))
    return out_dir
