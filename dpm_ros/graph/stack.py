"""Which dpm_ros nodes drive a car, with which parameters — for our simulator or an external one.

``dpm-ros up``, ``dpm-ros up --external``, ``dpm-ros collect --external`` and the tests start
the same nodes through these functions, so the parameter plumbing (interface file, sim time,
trigger, PI on or off, vehicle YAML, model files) exists once.  ``launch/drive.launch.py`` mirrors
it for ``ros2 launch``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dpm_ros.interface import Interface, load_interface


@dataclass(frozen=True)
class StackSettings:
    controller: str = "dpmr"            # dpmr | dpm | ffnn
    track: str = "circle"
    model: str = ""                     # controller model file ('' = the shipped one of the controller kind)
    interface: str = ""                 # interface YAML ('' = defaults)
    external: bool = False              # no vehicle_simulator of ours: settings from the interface's external block
    record: str = ""                    # bag directory ('' = none)
    mode: str = "realtime"              # our simulator's mode: realtime | lockstep (ignored with external)
    controller_params: dict[str, Any] = field(default_factory=dict)
    #: per-node overrides applied last, {label: {param: value}} (``up --set`` / ``--params-file``)
    node_params: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.controller not in ("dpmr", "dpm", "ffnn"):
            raise ValueError(f"controller must be dpmr, dpm or ffnn, got {self.controller!r}")
        if self.model and not Path(self.model).is_file():
            raise ValueError(f"model file {self.model} does not exist")
        if self.mode not in ("realtime", "lockstep"):
            raise ValueError(f"mode must be realtime or lockstep, got {self.mode!r}")


def interface_of(settings: StackSettings) -> Interface:
    return load_interface(settings.interface or None)


def common_params(settings: StackSettings, iface: Interface) -> dict[str, Any]:
    """Parameters every node of the stack gets: the interface file and, for an external sim, its time base."""
    out: dict[str, Any] = {}
    if settings.interface:
        out["interface"] = str(Path(settings.interface).resolve())
    if settings.external:
        out["use_sim_time"] = bool(iface.external.use_sim_time)
    return out


def controller_node_params(settings: StackSettings, iface: Interface) -> dict[str, Any]:
    from dpm_ros.experiments.control_experiments import controller_params

    p = {**controller_params(settings.controller), "track": settings.track, **common_params(settings, iface)}
    if settings.model:
        p["model"] = str(Path(settings.model).resolve())
    if settings.external:
        p["trigger"] = iface.external.controller_trigger
    elif settings.mode == "realtime":
        p["trigger"] = "timer"      # our simulator in realtime does not wait: on time, overrun-safe (msg_docs)
    if settings.external and iface.external.vehicle:
        p["vehicle"] = str(Path(iface.external.vehicle).resolve())
    return {**p, **settings.controller_params}


def estimator_node_params(settings: StackSettings, iface: Interface) -> dict[str, Any]:
    p = common_params(settings, iface)
    if settings.model:
        p["model"] = str(Path(settings.model).resolve())
    return p


def pi_needed(settings: StackSettings, iface: Interface) -> bool:
    return not settings.external or iface.external.speed_command == "pedals"


def pi_node_params(settings: StackSettings, iface: Interface) -> dict[str, Any]:
    p = common_params(settings, iface)
    if settings.external or settings.mode == "realtime":
        p["trigger"] = "odom"       # realtime: pedals on every odometry with the newest v_des
    return p


def recorded_topics(iface: Interface) -> list[str]:
    """Everything the contract names (absolute), plus /clock."""
    return ["/clock", *(t.absolute for t in iface.topics.values())]


def recorder_follows(node: Any, topics: list[str], recorder: str = "bag_recorder") -> bool:
    """Has the recorder subscribed to every one of ``topics`` that has a publisher now?

    Asked of the recorder's own subscriptions (other nodes read the same topics), before the first
    odometry: otherwise a fast lockstep run is over before the recorder's periodic discovery has
    found, say, the controller's predicted path.
    """
    for topic in topics:
        if node.count_publishers(topic) == 0:
            continue
        if not any(i.node_name == recorder for i in node.get_subscriptions_info_by_topic(topic)):
            return False
    return True


def start_stack(graph: Any, settings: StackSettings, *, recorder_params: dict[str, Any] | None = None) -> dict:
    """Start recorder (optional), PI (unless the sim takes v_des), estimator (DPM-R) and controller.

    Returns the started processes by label.  The simulator is the caller's (ours or external).
    """
    from dpm_ros.paths import config_file

    iface = interface_of(settings)
    procs = {}
    if settings.record:
        procs["bag_recorder"] = graph.start(
            "bag_recorder", params_files=[config_file("bag_recorder.yaml")],
            params={"output": str(settings.record), "compression": "zstd", "topics": recorded_topics(iface),
                    **({"use_sim_time": iface.external.use_sim_time} if settings.external else {}),
                    **(recorder_params or {}), **settings.node_params.get("bag_recorder", {})})
    if pi_needed(settings, iface):
        procs["pi_controller"] = graph.start("pi_controller", params_files=[config_file("pi_controller.yaml")],
                                             params={**pi_node_params(settings, iface),
                                                     **settings.node_params.get("pi_controller", {})})
    ctrl = {**controller_node_params(settings, iface), **settings.node_params.get("smppi_controller", {})}
    if ctrl.get("risk_aware"):
        procs["dpm_estimator"] = graph.start("dpm_estimator", params_files=[config_file("dpm_estimator.yaml")],
                                             params={**estimator_node_params(settings, iface),
                                                     **settings.node_params.get("dpm_estimator", {})})
    procs["smppi_controller"] = graph.start("smppi_controller", params_files=[config_file("smppi_controller.yaml")],
                                            params=ctrl)
    return procs
