"""The bring-your-own-vehicle acceptance figures on the independent toy simulator -> results/external.

Why a script and not a test: it runs the README's "Bring your own vehicle" block (the same parsing
and substitutions as ``test_byov_readme.py``) at full size — longer recordings, more epochs, long
drives — which does not fit a test run.  Then it drives the calibrated DPM-R on the circle
(R = 20 m) at each ``--drive-mu`` and reports mean speed against min(v_max, √(μ g R)) and whether
the car left the lane.  Deterministic seeds (campaign seed 0, training seed 0); wall-time effects
(the machine's load) remain.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=16 .venv/bin/python test/external/byov_results.py \
        --out results/external --minutes 10 --epochs 300 --duration 120 --drive-mu 1.0,0.4

``--samples`` is substituted into the README's ``samples=1024``, so it may carry more ``--set``s
(e.g. ``"256 --set smppi_controller.compile=false"`` where compiling takes longer than up's 300 s).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _helpers():
    spec = importlib.util.spec_from_file_location("byov_readme", HERE / "test_byov_readme.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _done(argv: list[str]) -> bool:
    """Has this README step's output been written already (``--resume``)?"""
    if argv[0] == "collect":
        return (Path(argv[argv.index("--out") + 1]) / "campaign.yaml").is_file()
    if argv[0] == "train":
        return Path(argv[argv.index("--out") + 1]).is_file()
    if argv[0] == "calibrate":
        m = Path(argv[argv.index("--model") + 1])
        return m.with_name(m.stem + ".calibration.yaml").is_file()
    return False


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--minutes", type=float, default=10.0, help="toy sim minutes per surface")
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--duration", type=float, default=120.0, help="[s wall] per drive")
    ap.add_argument("--samples", default="1024", help="controller K")
    ap.add_argument("--wet-mu", type=float, default=0.4, help="μ of the second recorded surface")
    ap.add_argument("--drive-mu", default="1.0,0.4", help="μ of the drives")
    ap.add_argument("--work", type=Path, default=None, help="work folder (default: a new temporary one)")
    ap.add_argument("--resume", action="store_true",
                    help="skip the collect / train / calibrate steps whose outputs exist in --work (drives always run)")
    args = ap.parse_args(argv)
    h = _helpers()
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.provenance import command_line, git_commit
    from dpm_ros.track import load_track

    h.SURFACE_MU["wet"] = args.wet_mu
    root = args.work or Path(tempfile.mkdtemp(prefix="byov_results_"))
    root.mkdir(parents=True, exist_ok=True)
    iface = h.write_interface(root)
    track = load_track("circle")
    radius = float(math.hypot(*track.start_pose[:2]))
    rows, v_max = [], None
    with NodeGraph(env=h.ROS_ENV, log_dir=root / "toy_logs") as graph:
        for cmd in h.readme_commands():
            argv_ = h.localize(cmd, root, iface, args.minutes, args.duration, args.epochs, args.samples)
            if args.resume and _done(argv_):
                print(f"byov_results: {argv_[0]} done before in {root}; skipped (--resume)")
                continue
            if argv_[0] == "collect":
                surface = argv_[argv_.index("--surface") + 1]
                toy = graph.start(h.TOY, label=f"toy_{surface}",
                                  params=h.toy_params(time_factor=4.0, mu=h.SURFACE_MU[surface]))
                res = subprocess.run([*h.dpm_ros_cmd(), *argv_], env=dict(os.environ), text=True, timeout=7200)
                toy.stop(timeout=10.0)
            elif argv_[0] == "up":
                for mu in (float(v) for v in args.drive_mu.split(",")):
                    rep_path = root / f"report_mu{mu:g}.json"
                    a = [x if x != str(root / "runs" / "my_car" / "report.json") else str(rep_path) for x in argv_]
                    a[a.index("--log-dir") + 1] = str(root / f"up_logs_mu{mu:g}")
                    res = h.run_up_with_toy(a, root, graph, track.start_pose, mu=mu)
                    if res.returncode != 0:
                        print(res.stdout[-3000:], file=sys.stderr)
                        return 1
                    rep = json.loads(rep_path.read_text())
                    from dpm_ros.mppi.settings import load_controller_settings

                    v_max = float(load_controller_settings()["speed_max"])
                    limit = min(v_max, math.sqrt(mu * 9.81 * radius))
                    rows.append({"mu": mu, "limit_mps": limit, "share": rep["mean_speed_mps"] / limit, **rep})
                continue
            else:
                res = subprocess.run([*h.dpm_ros_cmd(), *argv_], env=dict(os.environ), text=True, timeout=7200)
            if res.returncode != 0:
                return 1
    cal = (root / "models" / "my_car" / "dpm.calibration.yaml").read_text()
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"command": command_line(sys.argv[1:] if argv is None else argv, prog=f"python {Path(__file__).name}"),
           "git": git_commit(), "circle_radius_m": radius, "v_max_mps": v_max,
           "load_average_at_end": [round(v, 1) for v in os.getloadavg()], "cpus": os.cpu_count(), "drives": rows}
    (args.out / "results.json").write_text(json.dumps(doc, indent=2) + "\n")
    (args.out / "calibration.yaml").write_text(cal)
    lines = ["# Bring your own vehicle on the independent toy simulator", "",
             "The README's \"Bring your own vehicle\" block run against `test/external/toy_simulator.py` "
             "(collect dry μ 1.0 and wet μ "
             f"{args.wet_mu:g} → train → calibrate → DPM-R on the circle, R = {radius:g} m).", "",
             f"Command: `{doc['command']}` at `{doc['git']}`; load average at the end "
             f"{doc['load_average_at_end']} on {doc['cpus']} CPUs (the controller runs on wall time: a loaded "
             "machine overruns more periods).", "",
             "| μ | mean speed [m/s] | min(v_max, √(μgR)) [m/s] | share | laps | left lane | RMSE [m] | deadline misses |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mu']:g} | {r['mean_speed_mps']:.2f} | {r['limit_mps']:.2f} | {100 * r['share']:.0f} % | "
                     f"{r['laps']:.2f} | {'yes' if r['left_lane'] else 'no'} | {r['tracking_rmse_m']:.2f} | "
                     f"{r['deadline_misses']} |")
    lines += ["", "The calibration (`calibration.yaml`, next to the model in the run):", "", "```yaml", cal.strip(), "```", ""]
    (args.out / "README.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
