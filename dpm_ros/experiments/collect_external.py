"""Record training bags from *your* simulator (``dpm-ros collect --external``).

For each episode of the plan: start ``bag_recorder``, ``pi_controller`` (unless the simulator
takes v_des) and ``maneuver_driver`` on the topics of the interface file (after calling the
simulator's reset service, if the interface names one); once the recorder and the driver are
matched, let the driver answer
odometry until the odometry stamps span the episode's duration (the simulator's own time base,
sim or wall); stop the driver (your simulator's stale-command rule brakes the car) and finalize
the bag.  ``campaign.yaml`` lists the episodes and the recorded topic names, so ``dpm-ros train``
reads these bags whatever the topics are called.  Nothing here needs our simulator.
"""

from __future__ import annotations

import shlex
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import yaml

from dpm_ros.driving.campaign import Episode
from dpm_ros.experiments.collect import CollectError, episode_meta
from dpm_ros.graph.stack import (
    StackSettings,
    common_params,
    interface_of,
    pi_needed,
    pi_node_params,
    recorded_topics,
    recorder_follows,
)
from dpm_ros.paths import config_file


def _reset(probe, service: str, timeout: float, attempt: float = 5.0) -> None:
    """Call the simulator's reset (std_srvs/Trigger), re-sending until it answers or ``timeout``.

    Why re-send: with Fast DDS, ``wait_for_service`` returns once the request channel is matched,
    but the reply channel may not be yet; the server then logs "failed to send response (timeout)"
    and the client waits forever (seen in a clean-clone CI run).  A reset is idempotent.
    """
    import time

    from std_srvs.srv import Trigger

    client = probe.create_client(Trigger, service)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            raise CollectError(f"reset service {service} not available within {timeout:.0f} s")
        deadline = time.monotonic() + timeout
        while True:
            fut = client.call_async(Trigger.Request())
            if probe.spin_until(fut.done, min(attempt, max(0.1, deadline - time.monotonic()))):
                break
            client.remove_pending_request(fut)
            if time.monotonic() >= deadline:
                raise CollectError(f"reset service {service} failed: no answer within {timeout:.0f} s")
        if not fut.result().success:
            raise CollectError(f"reset service {service} failed: {fut.result().message}")
    finally:
        probe.destroy_client(client)


def record_external_episode(ep: Episode, bag: Path, settings: StackSettings, log_dir: Path,
                            timeout: float = 60.0, compression: str = "zstd") -> int:
    """Drive and record one episode; returns the number of odometry messages the driver saw."""
    from dpm_ros.graph.env import environment, session_env
    from dpm_ros.graph.monitor import GraphMonitor
    from dpm_ros.graph.processes import NodeGraph

    iface = interface_of(settings)
    env = session_env()
    base = common_params(settings, iface)
    driver = {"maneuver": ep.maneuver, "track": ep.track, "seed": int(ep.seed), "v_max": float(ep.v_max), **base}
    if iface.external.vehicle:
        driver["vehicle_config"] = str(Path(iface.external.vehicle).resolve())
    with environment(env), GraphMonitor(topics=("odom", "steering_cmd", "v_des"), interface=iface) as probe, \
            NodeGraph(env=env, log_dir=log_dir) as graph:
        watch = graph.guard(probe, finishers=())   # a node of ours that dies ends the run at once, by name
        if iface.external.reset_service:       # before anything records or drives: no jump inside a bag
            _reset(probe, iface.external.reset_service, timeout)
        rec = graph.start("bag_recorder", params_files=[config_file("bag_recorder.yaml")],
                          params={"output": str(bag), "topics": recorded_topics(iface), "discovery_period": 0.1,
                                  "compression": compression, "use_sim_time": bool(iface.external.use_sim_time)})
        if pi_needed(settings, iface):
            graph.start("pi_controller", params_files=[config_file("pi_controller.yaml")],
                        params=pi_node_params(settings, iface))
        drv = graph.start("maneuver_driver", params_files=[config_file("maneuver_driver.yaml")], params=driver)
        keys = ("steering_cmd", "v_des")
        if not probe.wait_for_publishers(keys, timeout=timeout):
            raise CollectError(f"{ep.name}: the maneuver driver did not come up; logs in {log_dir}")
        commands = [iface.topics[k].absolute for k in keys]
        if not probe.spin_until(lambda: recorder_follows(probe, commands), timeout):
            raise CollectError(f"{ep.name}: the recorder did not subscribe to the commands; logs in {log_dir}")
        probe.clear()
        if not probe.wait_for_publishers(("odom",), timeout=timeout):
            raise CollectError(f"{ep.name}: no odometry publisher on {iface.topics['odom'].absolute} "
                               f"within {timeout:.0f} s — is your simulator running on this ROS_DOMAIN_ID?")

        def span() -> float:
            od = probe.records["odom"]
            return (od[-1].t_ns - od[0].t_ns) * 1e-9 if len(od) > 1 else 0.0

        def done() -> bool:
            return span() >= ep.duration or not drv.running()

        # the simulator sets the pace (sim or wall time); allow it to be 10x slower than real time
        budget = timeout + 10.0 * ep.duration
        if not probe.spin_until(done, budget):
            raise CollectError(f"{ep.name}: {span():.1f} of {ep.duration:.1f} s of odometry within {budget:.0f} s "
                               f"(wall); logs in {log_dir}")
        watch.check()                  # the driver (or another node) ended: NodeDied names it
        n = len(probe.records["odom"])
        drv.stop(timeout=10.0)
        probe.spin_for(0.3)            # the last answers reach the recorder
        rc = rec.stop(timeout=30.0)
        if rc != 0:
            raise CollectError(f"{ep.name}: recorder exited {rc}; logs in {log_dir}")
    return n


def collect_external(episodes: Sequence[Episode], out_dir: str | Path, settings: StackSettings,
                     progress: bool = True, command: str | None = None, compression: str = "zstd") -> Path:
    """Record every episode into ``out_dir`` (new or empty) and write ``campaign.yaml``."""
    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()):
        raise CollectError(f"{out_dir} exists and is not empty; choose a new folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    iface = interface_of(settings)
    log_dir = Path(tempfile.mkdtemp(prefix="dpm_ros_collect_logs_"))
    eps = list(episodes)
    it = eps
    if progress:
        from tqdm import tqdm

        it = tqdm(eps, desc="collect (external)", unit="episode")
    t0 = time.monotonic()
    done = []
    for ep in it:
        record_external_episode(ep, out_dir / ep.name, settings, log_dir / ep.name, compression=compression)
        done.append(episode_meta(ep))
        manifest = {"command": command or " ".join(shlex.quote(a) for a in sys.argv), "external": True,
                    "interface": iface.source, "vehicle": iface.external.vehicle or "config/vehicle.yaml",
                    "topics": {k: t.absolute for k, t in iface.topics.items()},
                    "episodes": done, "wall_s": round(time.monotonic() - t0, 1),
                    "simulated_s": round(sum(e["duration_s"] for e in done), 1)}
        (out_dir / "campaign.yaml").write_text(yaml.safe_dump(manifest, sort_keys=False))
    return out_dir
