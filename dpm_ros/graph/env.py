"""Environment for ROS processes that must stay on this machine, each test session in its own domain."""

from __future__ import annotations

import contextlib
import os
import socket
import sys
from collections.abc import Iterator, Mapping

#: Domain ids tried by :func:`pick_domain_id` (Fast DDS port arithmetic allows at most 232).
DOMAIN_RANGE = (100, 232)
_PORT_BASE, _DOMAIN_GAIN = 7400, 250  # RTPS well-known ports: 7400 + 250·domain + offset


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(("", port))
        except OSError:
            return False
    return True


def domain_looks_free(domain_id: int) -> bool:
    """True when no DDS participant on this host seems to use ``domain_id``.

    Checks the discovery (7400 + 250·d) and the first participant's unicast metatraffic port
    (7410 + 250·d); a participant holding either makes the bind fail.  A heuristic: a participant
    that starts after the check can still collide, which is why the id also depends on the pid.
    """
    base = _PORT_BASE + _DOMAIN_GAIN * domain_id
    return _port_free(base) and _port_free(base + 10)


def pick_domain_id(seed: int | None = None, lo: int = DOMAIN_RANGE[0], hi: int = DOMAIN_RANGE[1]) -> int:
    """A domain id in [lo, hi] starting from ``seed`` (default: the pid) that looks unused."""
    span = hi - lo + 1
    start = (os.getpid() if seed is None else seed) % span
    for i in range(span):
        d = lo + (start + i) % span
        if domain_looks_free(d):
            return d
    return lo + start


def isolated_ros_env(domain_id: int | None = None, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A copy of ``base`` (default ``os.environ``) for ROS processes that stay on this machine.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``ROS_DOMAIN_ID`` (``domain_id`` or
    :func:`pick_domain_id`), ``AMENT_PREFIX_PATH=sys.prefix`` and unbuffered, uncoloured output;
    removes ``ROS_STATIC_PEERS`` and the deprecated ``ROS_LOCALHOST_ONLY`` so nothing widens discovery.
    """
    env = dict(os.environ if base is None else base)
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(pick_domain_id() if domain_id is None else int(domain_id))
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    return env


_MARKER = "DPM_ROS_ISOLATED_DOMAIN"


#: The DDS settings a user may export; any of them set means "my settings", none means "isolate me".
DDS_VARS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")
DISCOVERY_RANGES = ("OFF", "LOCALHOST", "SUBNET", "SYSTEM_DEFAULT")


def user_ros_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment for the nodes of a user-facing command: the user's DDS settings rule.

    An exported ``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and ``ROS_STATIC_PEERS`` are
    kept as they are (so ``ros2 topic list`` in the same shell, or a simulator on another machine,
    sees the graph); a missing discovery range becomes ``LOCALHOST`` (our commands never widen
    discovery by themselves) and a missing domain ROS's default 0.  Only when none of the three is
    set does it pick an isolated local domain (:func:`isolated_ros_env`).  A bad value is a ValueError.
    """
    src = dict(os.environ if base is None else base)
    exported = {k: src[k].strip() for k in DDS_VARS if src.get(k, "").strip()}
    if not exported:
        return isolated_ros_env(base=src)
    env = {k: v for k, v in src.items() if k not in DDS_VARS}
    env.update(exported)
    domain = env.setdefault("ROS_DOMAIN_ID", "0")
    if not domain.isdigit() or not 0 <= int(domain) <= DOMAIN_RANGE[1]:
        raise ValueError(f"ROS_DOMAIN_ID={domain!r} is not a DDS domain id (0 to {DOMAIN_RANGE[1]})")
    rng = env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if rng not in DISCOVERY_RANGES:
        raise ValueError(f"ROS_AUTOMATIC_DISCOVERY_RANGE={rng!r} is not one of {', '.join(DISCOVERY_RANGES)}")
    prefixes = [x for x in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if x]
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([sys.prefix, *(x for x in prefixes if x != sys.prefix)])
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    return env


def describe_dds(env: Mapping[str, str], base: Mapping[str, str] | None = None) -> str:
    """One line saying which DDS settings ``env`` uses and where each came from (printed at start)."""
    src = os.environ if base is None else base
    parts = []
    for key in DDS_VARS:
        value = env.get(key, "")
        if key == "ROS_STATIC_PEERS" and not value:
            continue
        origin = "exported" if src.get(key, "").strip() == value and value else (
            "isolated, picked" if key == "ROS_DOMAIN_ID" and not any(src.get(k, "").strip() for k in DDS_VARS)
            else "default")
        parts.append(f"{key}={value} ({origin})")
    return ", ".join(parts)


def session_env() -> dict[str, str]:
    """This process's environment if :func:`apply_isolated_env` set it up (tests), else :func:`user_ros_env`."""
    if os.environ.get(_MARKER) and os.environ.get(_MARKER) == os.environ.get("ROS_DOMAIN_ID"):
        return dict(os.environ)
    return user_ros_env()


def apply_isolated_env() -> dict[str, str]:
    """Make this process (and its children) use an isolated environment; idempotent per process tree.

    Test conftests call this at import, before rclpy initialises, so a pytest session picks one
    domain id and every in-process node and started process shares it.
    """
    if os.environ.get(_MARKER) and os.environ.get(_MARKER) == os.environ.get("ROS_DOMAIN_ID"):
        return dict(os.environ)
    env = isolated_ros_env()
    env[_MARKER] = env["ROS_DOMAIN_ID"]
    os.environ.update(env)
    for key in ("ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY"):
        os.environ.pop(key, None)
    return dict(os.environ)


@contextlib.contextmanager
def environment(env: Mapping[str, str]) -> Iterator[dict[str, str]]:
    """Run this process with exactly ``env`` inside the block (for in-process rclpy contexts such as
    :class:`~dpm_ros.graph.monitor.GraphMonitor` that must join a graph's isolated domain)."""
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    try:
        yield dict(env)
    finally:
        os.environ.clear()
        os.environ.update(saved)
