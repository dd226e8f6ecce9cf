"""Two "hosts" on this machine: two Linux network namespaces joined by one veth pair (no ROS import).

Why: a deployment splits the graph over machines, and DDS across a real network link behaves
differently from one host's shared memory / loopback (no SHM transport, unicast discovery to
static peers, a link that can go away).  Two network namespaces give each side its own loopback
and one interface on a private /30, with **no other link and no route** (no default route): the
traffic the test makes cannot leave them, and multicast has nowhere to go.

    with HostPair.create() as hosts:                  # root + iproute2 needed, else NetnsUnavailable
        hosts.a.prefix   # ['ip', 'netns', 'exec', 'dpmros-<pid>-<n>-a']: run a command on host a
        hosts.b.address  # '10.231.x.2'
        hosts.link_down(); hosts.link_up()           # cut and restore the link (both ends)
    # both namespaces deleted (and whatever still ran in them killed), also on an exception

Names carry the creating pid (``dpmros-<pid>-<n>-a/b``), so :func:`remove_stale` can clear what a
killed run left behind without touching another live run's namespaces.
"""

from __future__ import annotations

import itertools
import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass

PREFIX = "dpmros-"
_counter = itertools.count()


class NetnsUnavailable(RuntimeError):
    """This process cannot make network namespaces (not root, no ``ip``); the message says which."""


_probed: dict[int, str | None] = {}


def unavailable_reason() -> str | None:
    """Why namespaces cannot be made here (None: they can).  Root with iproute2 is tried once per
    process with a throw-away namespace (a container without CAP_SYS_ADMIN refuses it)."""
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is not installed"
    if os.geteuid() != 0:
        return "creating network namespaces needs root (this process is not)"
    if os.getpid() not in _probed:
        name = f"{PREFIX}{os.getpid()}-probe"
        res = _ip("netns", "add", name, check=False)
        _probed[os.getpid()] = (None if res.returncode == 0 else
                                f"`ip netns add` failed: {res.stderr.strip() or res.returncode}")
        _ip("netns", "delete", name, check=False)
    return _probed[os.getpid()]


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    res = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
    if check and res.returncode != 0:
        raise NetnsUnavailable(f"ip {' '.join(args)} failed: {res.stderr.strip() or res.returncode}")
    return res


def list_namespaces() -> list[str]:
    res = _ip("netns", "list", check=False)
    return [line.split()[0] for line in res.stdout.splitlines() if line.strip()]


def kill_namespace_processes(name: str, grace: float = 3.0) -> int:
    """SIGTERM, then SIGKILL after ``grace`` s, every process still in namespace ``name`` (ours: we
    made it); returns how many there were."""
    def pids() -> list[int]:
        res = _ip("netns", "pids", name, check=False)
        return [int(p) for p in res.stdout.split() if p.isdigit() and int(p) != os.getpid()]

    found = pids()
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in pids():
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace
        while pids() and time.monotonic() < deadline:
            time.sleep(0.05)
        if not pids():
            break
    return len(found)


def delete_namespace(name: str) -> None:
    """Kill what runs in it, then delete it (its veth end goes with it, and so the peer end)."""
    if name not in list_namespaces():
        return
    kill_namespace_processes(name)
    _ip("netns", "delete", name, check=False)


def remove_stale() -> list[str]:
    """Delete ``dpmros-<pid>-…`` namespaces whose creating process is gone; returns their names."""
    removed = []
    for name in list_namespaces():
        if not name.startswith(PREFIX):
            continue
        pid = name[len(PREFIX):].split("-")[0]
        if pid.isdigit() and not os.path.exists(f"/proc/{pid}"):
            delete_namespace(name)
            removed.append(name)
    return removed


@dataclass(frozen=True)
class Host:
    """One side: its namespace, veth end and address."""

    namespace: str
    device: str
    address: str

    @property
    def prefix(self) -> list[str]:
        """argv prefix that runs a command inside this host (``ip netns exec`` execs in place)."""
        return ["ip", "netns", "exec", self.namespace]

    def run(self, *argv: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
        return subprocess.run([*self.prefix, *argv], capture_output=True, text=True, timeout=timeout)

    def routes(self) -> list[str]:
        return [r for r in _ip("-n", self.namespace, "route", "show").stdout.splitlines() if r.strip()]


class HostPair:
    """Namespaces ``a`` and ``b`` joined by a veth pair on ``10.231.<k>.0/30``; a context manager
    that deletes both on exit."""

    def __init__(self, a: Host, b: Host) -> None:
        self.a, self.b = a, b
        self.cuts = 0

    @classmethod
    def create(cls, tag: str | None = None) -> HostPair:
        why = unavailable_reason()
        if why:
            raise NetnsUnavailable(why)
        remove_stale()
        n = next(_counter)
        tag = tag or f"{os.getpid()}-{n}"
        k = (os.getpid() * 7 + n) % 250 + 1
        short = f"{os.getpid() % 100000}{n % 10}"         # interface names: at most 15 characters
        a = Host(f"{PREFIX}{tag}-a", f"dpr{short}a", f"10.231.{k}.1")
        b = Host(f"{PREFIX}{tag}-b", f"dpr{short}b", f"10.231.{k}.2")
        pair = cls(a, b)
        try:
            for h in (a, b):
                _ip("netns", "add", h.namespace)
            _ip("link", "add", a.device, "type", "veth", "peer", "name", b.device)
            for h in (a, b):
                _ip("link", "set", h.device, "netns", h.namespace)
                _ip("-n", h.namespace, "addr", "add", f"{h.address}/30", "dev", h.device)
                _ip("-n", h.namespace, "link", "set", "lo", "up")
                _ip("-n", h.namespace, "link", "set", h.device, "up")
        except BaseException:
            pair.close()
            _ip("link", "delete", a.device, check=False)     # if it was made but not moved yet
            raise
        return pair

    def set_link(self, up: bool) -> None:
        """Both ends up or down (down: the kernel drops what either side sends)."""
        for h in (self.a, self.b):
            _ip("-n", h.namespace, "link", "set", h.device, "up" if up else "down")

    def link_down(self) -> None:
        self.set_link(False)
        self.cuts += 1

    def link_up(self) -> None:
        self.set_link(True)

    def close(self) -> None:
        for h in (self.a, self.b):
            delete_namespace(h.namespace)

    def __enter__(self) -> HostPair:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
