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
    #: ROS namespace of every node ('' = root): several cars on one domain, ``/car1/vehicle/odom`` ...
    namespace: str = ""
    #: SROS2 enclave root ('' = none): each node runs with ``--enclave <root>/<node>`` (the enclaves of
    #: config/sros2/dpm_ros.policy.xml under the root /dpm_ros; msg_docs/deploying.md)
    enclaves: str = ""

    def __post_init__(self) -> None:
        if self.controller not in ("dpmr", "dpm", "ffnn"):
            raise ValueError(f"controller must be dpmr, dpm or ffnn, got {self.controller!r}")
        if self.model and not Path(self.model).is_file():
            raise ValueError(f"model file {self.model} does not exist")
        if self.mode not in ("realtime", "lockstep"):
            raise ValueError(f"mode must be realtime or lockstep, got {self.mode!r}")
        object.__setattr__(self, "namespace", normalize_namespace(self.namespace))
        try:
            object.__setattr__(self, "enclaves", normalize_namespace(self.enclaves))
        except ValueError as err:
            raise ValueError(f"enclave root: {err}") from None


def normalize_namespace(ns: str) -> str:
    """``car1`` / ``/car1/`` -> ``/car1``; '' and '/' -> '' (root).  A ValueError for a name ROS refuses."""
    import re

    ns = (ns or "").strip().strip("/")
    if not ns:
        return ""
    if not all(re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", part) for part in ns.split("/")):
        raise ValueError(f"namespace {ns!r}: each part must start with a letter and hold only letters, digits, _")
    return "/" + ns


def placement(settings: StackSettings, node: str = "") -> dict[str, Any]:
    """``graph.start`` arguments that put ``node`` under the stack's namespace (and, with an enclave
    root, in its SROS2 enclave ``<root>/<node>``: the ``--enclave`` ros argument).

    The car's clock goes with it: ``/clock`` (absolute, what rclpy's TimeSource reads) is remapped
    to ``<ns>/clock``, so two simulators in lockstep on one domain each drive their own sim time
    instead of interleaving two clocks on one topic.  ``/diagnostics``, ``/rosout`` and
    ``/parameter_events`` stay global (ROS convention: one aggregator, one log)."""
    out: dict[str, Any] = {}
    if settings.enclaves and node:
        out["ros_args"] = ("--enclave", f"{settings.enclaves}/{node}")
    if settings.namespace:
        out.update(namespace=settings.namespace, remaps={"/clock": f"{settings.namespace}/clock"})
    return out


def scoped_files(settings: StackSettings, files: list, out_dir: Any) -> list:
    """The parameter files for a node under the stack's namespace.

    A params file's top-level key ``pi_controller`` means ``/pi_controller`` to rcl, so under
    ``/car1`` it would silently not apply (``use_sim_time`` false, every value the code default):
    the copy written to ``out_dir`` names ``/car1/pi_controller`` instead.  Without a namespace the
    files are used as they are."""
    if not settings.namespace:
        return list(files)
    import yaml

    out = []
    for f in files:
        doc = yaml.safe_load(Path(f).read_text()) or {}
        scoped = {(k if str(k).startswith("/") else f"{settings.namespace}/{k}"): v for k, v in doc.items()}
        dst = Path(out_dir) / f"{settings.namespace.strip('/').replace('/', '_')}_{Path(f).name}"
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_text(yaml.safe_dump(scoped, sort_keys=False))
        out.append(dst)
    return out


def check_namespaced(settings: StackSettings, iface: Interface) -> None:
    """With a namespace every contract topic must be relative (an absolute one would be shared by all cars)."""
    if not settings.namespace:
        return
    absolute = sorted(t.name for t in iface.topics.values() if t.name.startswith("/"))
    if absolute:
        raise ValueError(f"--namespace {settings.namespace}: the interface names absolute topics {absolute}, "
                         "which every car would share; make them relative")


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
    from dpm_ros.mppi.kinds import controller_params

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


def recorded_topics(iface: Interface, namespace: str = "") -> list[str]:
    """Everything the contract names (absolute, under ``namespace``), plus the car's clock."""
    ns = normalize_namespace(namespace)
    return [f"{ns}/clock", *(t.absolute if t.name.startswith("/") else f"{ns}{t.absolute}" for t in iface.topics.values())]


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
    check_namespaced(settings, iface)
    def at(node: str) -> dict[str, Any]:
        return placement(settings, node)

    procs = {}
    if settings.record:
        procs["bag_recorder"] = graph.start(
            "bag_recorder", params_files=scoped_files(settings, [config_file("bag_recorder.yaml")], graph.log_dir), **at("bag_recorder"),
            params={"output": str(settings.record), "compression": "zstd",
                    "topics": recorded_topics(iface, settings.namespace),
                    **({"use_sim_time": iface.external.use_sim_time} if settings.external else {}),
                    **(recorder_params or {}), **settings.node_params.get("bag_recorder", {})})
    if pi_needed(settings, iface):
        procs["pi_controller"] = graph.start("pi_controller",
                                             params_files=scoped_files(settings, [config_file("pi_controller.yaml")],
                                                                       graph.log_dir), **at("pi_controller"),
                                             params={**pi_node_params(settings, iface),
                                                     **settings.node_params.get("pi_controller", {})})
    ctrl = {**controller_node_params(settings, iface), **settings.node_params.get("smppi_controller", {})}
    if ctrl.get("risk_aware"):
        procs["dpm_estimator"] = graph.start("dpm_estimator",
                                             params_files=scoped_files(settings, [config_file("dpm_estimator.yaml")],
                                                                       graph.log_dir), **at("dpm_estimator"),
                                             params={**estimator_node_params(settings, iface),
                                                     **settings.node_params.get("dpm_estimator", {})})
    procs["smppi_controller"] = graph.start(
        "smppi_controller", params_files=scoped_files(settings, [config_file("smppi_controller.yaml")], graph.log_dir),
        params=ctrl, **at("smppi_controller"))
    return procs
