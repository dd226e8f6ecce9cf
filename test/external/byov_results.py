"""The bring-your-own-vehicle acceptance figures on the independent toy simulator -> results/external.

Why a script and not a test: it runs the README's "Bring your own vehicle" block (the same parsing
and substitutions as ``test_byov_readme.py``) at full size — longer recordings, more epochs, long
drives — which does not fit a test run.  Then it drives the calibrated DPM-R on the circle
(R = 20 m) at each ``--drive-mu`` and reports mean speed against min(v_max, √(μ g R)) and whether
the car left the lane.  Deterministic seeds (campaign seed 0, training seed 0).

Modes: ``synchronous`` (default for the collection and the first drives): the toy in its lockstep
mode, the interface saying ``controller_trigger: odom``; it steps only when the graph has answered,
so the recordings, the drives and their scores do not depend on the machine's load, and
``--duration`` counts the toy's seconds.  ``realtime``: the toy on paced sim time (4x while
collecting, 1x driving), the controller on its own 10 Hz timer; a loaded machine overruns periods
(deadline misses), so that row says what the load was.  ``--drive-modes synchronous,realtime``
drives the same model both ways.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=16 .venv/bin/python test/external/byov_results.py \
        --out results/external --minutes 10 --epochs 300 --duration 120 --drive-mu 1.0,0.4 \
        --drive-modes synchronous,realtime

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
MODES = ("synchronous", "realtime")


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


def drive_diagnostics(bag: Path, odom_topic: str) -> dict:
    """Why a DPM-R drive went at the speed it did, from its recorded bag (``--record``): the risk
    signal (ΔCα, Cα,r), the v_ref it gave, the speed actually driven and the rear slip angle."""
    import numpy as np
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    topics = {"/estimator/cornering_stiffness", "/controller/diagnostics", "/estimator/slip_angles", odom_topic}
    stiff, vref, alpha, vx = {}, {}, {}, {}
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            for _, ch, _, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=sorted(topics)):
                t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                if ch.topic == "/estimator/cornering_stiffness":
                    stiff[t] = (m.vector.x, m.vector.y, m.vector.z)
                elif ch.topic == "/estimator/slip_angles":
                    alpha[t] = m.vector.y
                elif ch.topic == odom_topic:
                    vx[t] = m.twist.twist.linear.x
                elif m.status:
                    kv = {k.key: k.value for k in m.status[0].values}
                    if "v_ref" in kv:
                        vref[t] = float(kv["v_ref"])
    if not stiff or not vref:
        return {}
    c = np.array([stiff[t] for t in sorted(stiff)])
    v = np.array([vref[t] for t in sorted(vref)])
    a = np.abs(np.array([alpha[t] for t in sorted(alpha)])) if alpha else np.zeros(1)
    speed = np.array([vx[t] for t in sorted(vx)]) if vx else np.zeros(1)
    return {"periods": int(len(c)), "c_alpha_threshold": float(c[0, 2]),
            "c_alpha_rear_p10_p50_p90": [float(x) for x in np.percentile(c[:, 0], [10, 50, 90])],
            "share_delta_c_alpha_positive": float(np.mean(c[:, 1] > 0)),
            "delta_c_alpha_p50_p90": [float(x) for x in np.percentile(c[:, 1], [50, 90])],
            "v_ref_mean": float(np.mean(v)), "v_ref_p10_p50_p90": [float(x) for x in np.percentile(v, [10, 50, 90])],
            "vx_mean": float(np.mean(speed)), "abs_alpha_rear_p50_p90": [float(x) for x in np.percentile(a, [50, 90])]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--minutes", type=float, default=10.0, help="toy sim minutes per surface")
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--duration", type=float, default=120.0,
                    help="[s] per drive: seconds of the toy's clock (use_sim_time), from controller ready")
    ap.add_argument("--samples", default="1024", help="controller K")
    ap.add_argument("--wet-mu", type=float, default=0.4, help="μ of the second recorded surface")
    ap.add_argument("--drive-mu", default="1.0,0.4", help="μ of the drives")
    ap.add_argument("--collect-mode", choices=MODES, default="synchronous", help="the toy while recording")
    ap.add_argument("--drive-modes", default="synchronous", help=f"comma-separated, of {', '.join(MODES)}")
    ap.add_argument("--work", type=Path, default=None, help="work folder (default: a new temporary one)")
    ap.add_argument("--record", action="store_true",
                    help="also record each drive (up --record) and summarise why it went at its speed: ΔCα, Cα,r, "
                         "v_ref, rear slip (drive_diagnostics; the README block itself records nothing)")
    ap.add_argument("--resume", action="store_true",
                    help="skip the collect / train / calibrate steps whose outputs exist in --work (drives always run)")
    args = ap.parse_args(argv)
    drive_modes = [m.strip() for m in args.drive_modes.split(",") if m.strip()]
    if not drive_modes or set(drive_modes) - set(MODES):
        ap.error(f"--drive-modes: comma-separated of {', '.join(MODES)}")
    h = _helpers()
    from dpm_ros.graph.processes import NodeGraph
    from dpm_ros.provenance import command_line, git_commit
    from dpm_ros.track import load_track

    h.SURFACE_MU["wet"] = args.wet_mu
    root = args.work or Path(tempfile.mkdtemp(prefix="byov_results_"))
    root.mkdir(parents=True, exist_ok=True)
    collect_sync = args.collect_mode == "synchronous"
    iface = h.write_interface(root, synchronous=collect_sync)
    drive_iface = {}
    for mode in drive_modes:
        (root / mode).mkdir(exist_ok=True)
        drive_iface[mode] = h.write_interface(root / mode, synchronous=mode == "synchronous")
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
                                  params=h.toy_params(collect_sync, time_factor=4.0, mu=h.SURFACE_MU[surface]))
                res = subprocess.run([*h.dpm_ros_cmd(), *argv_], env=dict(os.environ), text=True, timeout=7200)
                toy.stop(timeout=10.0)
            elif argv_[0] == "up":
                for mode in drive_modes:
                    for mu in (float(v) for v in args.drive_mu.split(",")):
                        tag = f"{mode}_mu{mu:g}"
                        rep_path = root / f"report_{tag}.json"
                        a = [str(drive_iface[mode]) if x == str(iface) else x for x in argv_]
                        a = [x if x != str(root / "runs" / "my_car" / "report.json") else str(rep_path) for x in a]
                        a[a.index("--log-dir") + 1] = str(root / f"up_logs_{tag}")
                        bag = root / "drives" / tag
                        if args.record:
                            import shutil

                            shutil.rmtree(bag, ignore_errors=True)
                            bag.parent.mkdir(parents=True, exist_ok=True)
                            a += ["--record", str(bag)]
                        res = h.run_up_with_toy(a, root, graph, track.start_pose, mu=mu,
                                                synchronous=mode == "synchronous", wait_s=7200.0)
                        if res.returncode != 0:
                            print(res.stdout[-3000:], file=sys.stderr)
                            return 1
                        rep = json.loads(rep_path.read_text())
                        from dpm_ros.mppi.settings import load_controller_settings

                        v_max = float(load_controller_settings()["speed_max"])
                        limit = min(v_max, math.sqrt(mu * 9.81 * radius))
                        rows.append({"mode": mode, "mu": mu, "limit_mps": limit, "share": rep["mean_speed_mps"] / limit,
                                     "load_average_after": [round(v, 1) for v in os.getloadavg()], **rep})
                        if args.record:
                            rows[-1]["diagnostics"] = drive_diagnostics(bag, h.TOY_TOPICS["odom"])
                            print(f"byov_results: {tag} diagnostics {rows[-1]['diagnostics']}")
                        print(f"byov_results: {tag}: {rep['mean_speed_mps']:.2f} m/s = {100 * rows[-1]['share']:.0f} % "
                              f"of {limit:.2f}, left lane {rep['left_lane']}, load {rows[-1]['load_average_after']}")
                continue
            else:
                res = subprocess.run([*h.dpm_ros_cmd(), *argv_], env=dict(os.environ), text=True, timeout=7200)
            if res.returncode != 0:
                return 1
    cal = (root / "models" / "my_car" / "dpm.calibration.yaml").read_text()
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"command": command_line(sys.argv[1:] if argv is None else argv, prog=f"python {Path(__file__).name}"),
           "git": git_commit(), "circle_radius_m": radius, "v_max_mps": v_max, "collect_mode": args.collect_mode,
           "load_average_at_end": [round(v, 1) for v in os.getloadavg()], "cpus": os.cpu_count(), "drives": rows}
    (args.out / "results.json").write_text(json.dumps(doc, indent=2) + "\n")
    (args.out / "calibration.yaml").write_text(cal)
    lines = ["# Bring your own vehicle on the independent toy simulator", "",
             "The README's \"Bring your own vehicle\" block run against `test/external/toy_simulator.py` "
             "(collect dry μ 1.0 and wet μ "
             f"{args.wet_mu:g} → train → calibrate → DPM-R on the circle, R = {radius:g} m).", "",
             f"Command: `{doc['command']}` at `{doc['git']}`; {doc['cpus']} CPUs, load average at the end "
             f"{doc['load_average_at_end']}.", "",
             f"Recorded with the toy in its {args.collect_mode} mode.  *synchronous*: the toy's lockstep mode "
             "(`controller_trigger: odom`): it steps only when the graph has answered, so the row does not depend on "
             "the machine's load and `--duration` counts the toy's seconds.  *realtime*: paced sim time at 1x, "
             "the controller on its own 10 Hz timer: a period whose plan is late is a deadline miss, so that row "
             "depends on the load (given after each drive).", "",
             "| mode | μ | mean speed [m/s] | min(v_max, √(μgR)) [m/s] | share | laps | left lane | time out of lane [s] "
             "| RMSE [m] | deadline misses | load after |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mode']} | {r['mu']:g} | {r['mean_speed_mps']:.2f} | {r['limit_mps']:.2f} | "
                     f"{100 * r['share']:.0f} % | {r['laps']:.2f} | {'yes' if r['left_lane'] else 'no'} | "
                     f"{r['time_out_of_lane_s']:.1f} | {r['tracking_rmse_m']:.2f} | {r['deadline_misses']} | "
                     f"{r['load_average_after'][0]:g} |")
    diag = [r for r in rows if r.get("diagnostics")]
    if diag:
        lines += ["", "Why each drive went at its speed (`--record`: the drive's bag; ΔCα, Cα,r from "
                  "`estimator/cornering_stiffness`, v_ref from `controller/diagnostics`, α_r from `estimator/slip_angles`):",
                  "", "| mode | μ | C_α,th | Cα,r p10 / p50 / p90 | ΔCα > 0 | ΔCα p50 / p90 | v_ref mean (p10 / p50 / p90) "
                  "| vx mean | \\|α_r\\| p50 / p90 [rad] |", "|---|---|---|---|---|---|---|---|---|"]
        for r in diag:
            d = r["diagnostics"]
            lines.append(f"| {r['mode']} | {r['mu']:g} | {d['c_alpha_threshold']:.0f} | "
                         + " / ".join(f"{x:.0f}" for x in d["c_alpha_rear_p10_p50_p90"])
                         + f" | {100 * d['share_delta_c_alpha_positive']:.0f} % | "
                         + " / ".join(f"{x:.0f}" for x in d["delta_c_alpha_p50_p90"])
                         + f" | {d['v_ref_mean']:.2f} (" + " / ".join(f"{x:.2f}" for x in d["v_ref_p10_p50_p90"])
                         + f") | {d['vx_mean']:.2f} | " + " / ".join(f"{x:.3f}" for x in d["abs_alpha_rear_p50_p90"])
                         + " |")
    lines += ["", "The calibration (`calibration.yaml`, next to the model in the run):", "", "```yaml", cal.strip(), "```", ""]
    (args.out / "README.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
