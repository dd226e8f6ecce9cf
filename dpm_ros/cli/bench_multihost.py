"""``dpm-ros bench multihost``: the closed loop split over two hosts, against one host.

Two network namespaces joined by a veth pair stand in for two machines (root and iproute2
needed; removed at the end, also on failure).  Simulator + PI run on the vehicle host, estimator +
controller on the planner host; DDS: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and
``ROS_STATIC_PEERS=<the other host>`` on each side, as a user sets them.

1. lockstep, one host and two hosts: laps, RMSE and step count must be equal (the drive logs too);
2. realtime, one host and two hosts: state -> command p50/p99 (odometry received -> steering
   received, on the vehicle host: the link crossed both ways);
3. realtime on two hosts with the link cut (both veth ends down ``--cut-s`` s at ``--cut-at`` s sim):
   commands during the cut, the vehicle side's safe stop, the loop resuming.

The controller runs as shipped (config/smppi_controller.yaml: compiled model step, K = 1024, T = 30,
in realtime the deadline-keeping K ladder down to 256); ``--samples`` / ``--horizon`` /
``--no-compile`` override it.  The 1-min load average is recorded at the start, between the
phases and at the end: realtime figures on a shared CPU depend on it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from dataclasses import asdict, replace
from pathlib import Path


def add_parser(bsub: argparse._SubParsersAction) -> None:
    s = bsub.add_parser("multihost", help="the graph split over two hosts (network namespaces) vs one host",
                        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("--laps", type=int, default=1, help="lockstep laps (default 1)")
    s.add_argument("--mu", type=float, default=0.5)
    s.add_argument("--samples", type=int, default=None, help="SMPPI samples K (default: the shipped 1024)")
    s.add_argument("--horizon", type=int, default=None, help="SMPPI horizon T (default: the shipped 30)")
    s.add_argument("--no-compile", dest="compile", action="store_false",
                   help="run the model step eager (default: compiled, as shipped)")
    s.add_argument("--realtime-seconds", type=float, default=30.0, help="[s sim] each realtime drive (default 30)")
    s.add_argument("--cut-at", type=float, default=10.0, help="[s sim] the link goes down (default 10)")
    s.add_argument("--cut-s", type=float, default=2.0, help="[s wall] down for this long (default 2)")
    s.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: a free local one)")
    s.add_argument("--log-dir", type=Path, default=None, help="node logs (default: a temporary folder)")
    s.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    s.set_defaults(func=run_multihost)


def run_multihost(args: argparse.Namespace) -> int:
    from dpm_ros.experiments.multihost import SplitRun, run_one_host, run_two_hosts
    from dpm_ros.graph.env import pick_domain_id
    from dpm_ros.graph.netns import HostPair, unavailable_reason
    from dpm_ros.provenance import command_line

    why = unavailable_reason()
    if why:
        print(f"bench multihost: cannot make two hosts here: {why}")
        return 2
    domain = args.domain if args.domain is not None else pick_domain_id()
    logs = Path(args.log_dir or tempfile.mkdtemp(prefix="dpm_ros_multihost_"))
    ctrl = {"model": "dpm", "risk_aware": True, "compile": bool(args.compile),
            **({"samples": args.samples} if args.samples is not None else {}),
            **({"horizon": args.horizon} if args.horizon is not None else {})}
    lock = SplitRun(mode="lockstep", mu=args.mu, laps=args.laps, max_time=40.0 * args.laps, controller=ctrl)
    rt = replace(lock, mode="realtime", laps=100, max_time=args.realtime_seconds)
    cut = replace(rt, cut_at=args.cut_at, cut_s=args.cut_s)
    out: dict = {"command": command_line(getattr(args, "argv", [])), "domain": domain,
                 "settings": {"lockstep": asdict(lock), "realtime": asdict(rt), "cut": asdict(cut)},
                 "machine": {"processor": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                             "load_1min_at_start": os.getloadavg()[0]}}
    t0 = time.monotonic()
    loads = out["machine"]["load_1min"] = {}

    def load(phase: str) -> None:
        loads[phase] = round(os.getloadavg()[0], 2)

    print(f"bench multihost: lockstep on one host ({args.laps} lap(s), {ctrl}) ...", flush=True)
    one, one_csv = run_one_host(lock, domain, logs / "lockstep_one")
    with HostPair.create() as hosts:
        out["hosts"] = {"vehicle": asdict(hosts.b), "planner": asdict(hosts.a), "routes_vehicle": hosts.b.routes(),
                        "routes_planner": hosts.a.routes()}
        print(f"bench multihost: lockstep on two hosts ({hosts.b.address} vehicle, {hosts.a.address} planner) ...",
              flush=True)
        load("lockstep_one_done")
        two = run_two_hosts(lock, hosts, domain, logs / "lockstep_two")
        load("lockstep_two_done")
        same_log = Path(one_csv).read_text() == Path(two["csv"]).read_text()
        out["lockstep"] = {"one_host": one, "two_hosts": two["summary"], "drive_logs_identical": same_log,
                           "equal": same_log and all(one[k] == two["summary"][k] for k in ("laps", "rmse_m", "steps"))}
        print(f"  one host: {one['laps']} lap(s), RMSE {one['rmse_m']:.4f} m, {one['steps']} steps; two hosts: "
              f"{two['summary']['laps']} lap(s), RMSE {two['summary']['rmse_m']:.4f} m, {two['summary']['steps']} steps; "
              f"equal: {out['lockstep']['equal']}", flush=True)
        print(f"bench multihost: realtime {args.realtime_seconds:g} s on one host and on two ...", flush=True)
        rt_one, _ = run_one_host(rt, domain, logs / "realtime_one")
        load("realtime_one_done")
        rt_two = run_two_hosts(rt, hosts, domain, logs / "realtime_two")["summary"]
        load("realtime_two_done")
        out["realtime"] = {"one_host": rt_one, "two_hosts": rt_two}
        for name, r in (("one host", rt_one), ("two hosts", rt_two)):
            lat = r["latency_ms"]
            print(f"  {name}: state -> command p50 {lat.get('p50', float('nan')):.1f} ms, p99 "
                  f"{lat.get('p99', float('nan')):.1f} ms (n {lat['n']}); RMSE {r['rmse_m']:.2f} m, "
                  f"mean {r['mean_speed']:.1f} m/s", flush=True)
        print(f"bench multihost: realtime on two hosts, link down {args.cut_s:g} s at {args.cut_at:g} s ...", flush=True)
        res = run_two_hosts(cut, hosts, domain, logs / "link_cut")
        load("link_cut_done")
        out["link_cut"] = {**res["link_cut"], "summary": res["summary"]}
        lc = out["link_cut"]
        lc["recovered"] = bool(lc.get("fresh_commands_after_up", 0) > 0 and lc.get("left_track") is False)
        print("  " + ", ".join(f"{k} {v}" for k, v in res["link_cut"].items()), flush=True)
    out["namespaces_left"] = [n for n in _namespaces() if n in (out["hosts"]["vehicle"]["namespace"],
                                                                out["hosts"]["planner"]["namespace"])]
    out["wall_s"] = round(time.monotonic() - t0, 1)
    out["machine"]["load_1min_at_end"] = os.getloadavg()[0]
    out["log_dir"] = str(logs)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1) + "\n")
        print(f"bench multihost: wrote {args.json}")
        _link_cut_figure(args.json, logs / "link_cut", out)
    ok = out["lockstep"]["equal"] and out["link_cut"]["recovered"]
    return 0 if ok else 1


def _link_cut_figure(json_path: Path, run_dir: Path, out: dict) -> None:
    """The cut run's drive and timeline CSVs beside the JSON (link_cut/) and its figure link_cut.png."""
    import shutil

    from dpm_ros.experiments.multihost_plot import plot_link_cut

    dst = json_path.parent / "link_cut"
    dst.mkdir(parents=True, exist_ok=True)
    for name in ("drive.csv", "timeline.csv"):
        if (run_dir / name).is_file():
            shutil.copyfile(run_dir / name, dst / name)
    if (dst / "timeline.csv").is_file():
        png = plot_link_cut(dst, out["link_cut"], json_path.parent / "link_cut.png", out["settings"]["cut"]["track"])
        print(f"bench multihost: wrote {png}")


def _namespaces() -> list[str]:
    from dpm_ros.graph.netns import list_namespaces

    return list_namespaces()
