"""``dpm-ros experiment circular|racetrack``: the paper's control experiments → results folder.

Over the real ROS graph in lockstep by default; ``--in-process`` runs the same loop in this process
(the same numbers, faster).  Writes ``results.json`` (one row per run), ``README.md``, plots and
each run's log under ``runs/``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

CONTROLLERS = ("ffnn", "dpm", "dpmr", "oracle")


def _floats(t: str) -> list[float]:
    return [float(v) for v in t.split(",") if v.strip()]


def _ctrls(t: str) -> list[str]:
    out = [v.strip() for v in t.split(",") if v.strip()]
    if not out or any(v not in CONTROLLERS for v in out):
        raise argparse.ArgumentTypeError(f"controllers are {', '.join(CONTROLLERS)}; got {t!r}")
    return out


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiment", help="the paper's control experiments (circular track, race track)",
                       description=__doc__)
    p.add_argument("name", choices=("circular", "racetrack", "sensing"),
                   help="sensing: the estimator and DPM-R under realistic odometry (issue [L], results/sensing; "
                   "in-process only)")
    p.add_argument("--controllers", type=_ctrls, default=None, help="default: ffnn,dpm,dpmr (racetrack: dpm,dpmr); 'oracle' "
                   "(the upper bound: the DPM with the simulator's tires at the true μ) needs --in-process")
    p.add_argument("--mu", type=_floats, default=None, help="circle friction levels (default 0.65,0.6,0.55,0.5,0.45,0.4)")
    p.add_argument("--laps", type=int, default=10)
    p.add_argument("--track", default="racetrack_790",
                   help="racetrack: the track (config/tracks name or YAML path), e.g. racetrack_790_tight")
    p.add_argument("--in-process", action="store_true", help="run in this process instead of over the ROS graph")
    p.add_argument("--out", type=Path, default=None, help="default: results/<name>")
    p.add_argument("--notes", type=Path, default=None, help="Markdown appended to the README as 'Notes'")
    p.add_argument("--set", action="append", default=[], metavar="[NODE.]NAME=VALUE",
                   help="override a parameter for every controller alike (YAML value), the syntax of 'dpm-ros up --set': "
                   "smppi_controller.samples=512 (a bare NAME is a smppi_controller setting, e.g. samples=512) or "
                   "dpm_estimator.c_alpha_threshold=110000 (DPM-R's estimator, in-process and over the graph alike)")
    p.add_argument("--jobs", type=int, default=1, help="runs in parallel processes (each deterministic, 1 torch thread)")
    p.add_argument("--report-only", action="store_true",
                   help="rebuild README and plots from an existing results.json and run logs (no driving)")
    g = p.add_argument_group("sensing")
    g.add_argument("--presets", default="ideal,rtk_ins,consumer_ins,wheel_imu_ekf",
                   help="sensing presets (config/sensing.yaml) for 'sensing'")
    g.add_argument("--race-laps", type=int, default=1, help="sensing: race-track laps per run (0 = none)")
    g.add_argument("--race-presets", default=None, help="sensing: presets driven on the race track (default: all)")
    g.add_argument("--remedy-tau", type=float, default=1.0,
                   help="sensing: the remedy's Cα,r low-pass τ [s] (dpm_estimator stiffness_filter_tau; 0 = none)")
    g.add_argument("--remedy-floor", type=float, default=0.0,
                   help="sensing: the remedy's noise floor in the risk law [N/rad] (smppi_controller risk_floor; "
                   "0 = none), applied together with --remedy-tau")
    g.add_argument("--resume", action="store_true",
                   help="sensing: reuse the closed-loop runs an earlier invocation drove into --out (runs/*.json, "
                   "same laps and seed) instead of driving them again")
    g.add_argument("--seed", type=int, default=0, help="sensing: seed of the sensing model")
    g.add_argument("--compare-models", default=None, metavar="LABEL=FILE,...",
                   help="sensing: instead of the experiment, compare DPM files (e.g. trained on data recorded with "
                   "collect --sensing) on the estimator and DPM-R under each of --presets, --mu and --laps "
                   "(default out: results/sensing/training)")
    g.add_argument("--remedy-presets", default="consumer_ins,wheel_imu_ekf",
                   help="sensing: presets also driven with the remedy ('' = none)")
    p.set_defaults(func=run)


def run_sensing(args: argparse.Namespace) -> int:
    """``experiment sensing``: both parts in-process (:mod:`dpm_ros.experiments.sensing_experiment`)."""
    from dpm_ros.experiments.sensing_experiment import MU_CIRCLE, run_experiment
    from dpm_ros.provenance import command_line, git_commit
    from dpm_ros.vehicle.sensing import load_sensing

    out = args.out or Path("results") / "sensing"
    if args.report_only:                                       # README and the closed-loop plot from results.json
        from dpm_ros.experiments.sensing_report import rebuild

        rebuild(out)
        print(f"wrote {out / 'README.md'}")
        return 0
    if not args.in_process:
        raise ValueError("experiment sensing runs in-process (--in-process): deterministic, the lockstep graph's floats")
    if args.compare_models is not None:
        return run_compare_models(args)
    if args.laps < 1 or args.race_laps < 0 or not (args.remedy_tau >= 0) or not (args.remedy_floor >= 0):
        raise ValueError("need --laps >= 1, --race-laps >= 0, --remedy-tau >= 0 and --remedy-floor >= 0")
    remedy_presets = [v.strip() for v in args.remedy_presets.split(",") if v.strip()]
    if remedy_presets and args.remedy_tau == 0 and args.remedy_floor == 0:
        raise ValueError("--remedy-presets given without a remedy: need --remedy-tau > 0 or --remedy-floor > 0")
    presets = [v.strip() for v in args.presets.split(",") if v.strip()]
    race = None if args.race_presets is None else [v.strip() for v in args.race_presets.split(",") if v.strip()]
    for name in presets + (race or []):
        load_sensing(name)                                     # a typo fails now, not after an hour
    res = run_experiment(args.out or Path("results") / "sensing", presets=presets, mus=args.mu or MU_CIRCLE,
                         circle_laps=args.laps, race_laps=args.race_laps, race_presets=race,
                         remedy_tau=args.remedy_tau, jobs=args.jobs, seed=args.seed,
                         remedy_presets=remedy_presets, remedy_floor=args.remedy_floor, resume=args.resume,
                         provenance={"command": command_line(args.argv), "git": git_commit()})
    print(f"wrote {(args.out or Path('results') / 'sensing') / 'README.md'} ({len(res['closed_loop'])} closed-loop runs)")
    return 0


def run_compare_models(args: argparse.Namespace) -> int:
    """``experiment sensing --compare-models``: :mod:`dpm_ros.experiments.sensing_training`."""
    from dpm_ros.experiments.sensing_training import compare_models, parse_models
    from dpm_ros.provenance import command_line, git_commit
    from dpm_ros.vehicle.sensing import load_sensing

    models = parse_models(args.compare_models)
    presets = [v.strip() for v in args.presets.split(",") if v.strip()]
    for name in presets:
        load_sensing(name)
    if args.laps < 1:
        raise ValueError("need --laps >= 1")
    out = args.out or Path("results") / "sensing" / "training"
    res = compare_models(models, presets, args.mu or [0.4], args.laps, out, seed=args.seed,
                         provenance={"command": command_line(args.argv), "git": git_commit()})
    print(f"wrote {out / 'README.md'} ({len(res['closed_loop'])} closed-loop runs)")
    return 0


def split_overrides(items: list[str], in_process: bool) -> tuple[dict, dict]:
    """``--set`` items -> (smppi_controller settings, dpm_estimator parameters), each checked now (a typo
    fails before an hour of driving).  ``node.param=value`` is :mod:`dpm_ros.graph.overrides`' syntax
    (``dpm-ros up --set``); a bare ``NAME=VALUE`` stays a controller setting (the older form)."""
    import math

    from dpm_ros.experiments.control_experiments import ESTIMATOR_IN_PROCESS
    from dpm_ros.graph.overrides import check, parse_set

    bare = [i for i in items if "." not in i.partition("=")[0]]
    for item in bare:
        if "=" not in item:
            raise ValueError(f"--set wants NAME=VALUE or node.NAME=VALUE, got {item!r}")
    nodes = parse_set([i if i not in bare else f"smppi_controller.{i}" for i in items])
    other = sorted(set(nodes) - {"smppi_controller", "dpm_estimator"})
    if other:
        raise ValueError(f"experiment --set sets smppi_controller.* and dpm_estimator.* only, not {', '.join(other)} "
                         "(the simulator's track and μ are the experiment's own)")
    ctrl = dict(nodes.get("smppi_controller", {}))
    est = check({"dpm_estimator": nodes["dpm_estimator"]})["dpm_estimator"] if "dpm_estimator" in nodes else {}
    if "model" in est:
        raise ValueError("dpm_estimator.model follows the controller's model: set smppi_controller.model instead")
    if in_process and set(est) - set(ESTIMATOR_IN_PROCESS):
        raise ValueError(f"--in-process applies dpm_estimator.{', '.join(ESTIMATOR_IN_PROCESS)} only, not "
                         f"{', '.join(sorted(set(est) - set(ESTIMATOR_IN_PROCESS)))} (a node parameter: run over the graph)")
    est = {k: v for k, v in est.items() if not (isinstance(v, float) and math.isnan(v))}   # NaN = the configured one
    if ctrl:
        from dpm_ros.mppi.settings import load_controller_settings

        load_controller_settings(overrides=ctrl)               # unknown names fail now, not after an hour
    return ctrl, est


def _drive_and_save(r, in_process: bool, overrides: dict, out: Path, progress: bool = False,
                    estimator: dict | None = None) -> dict:
    """One run → its summary row (its log saved under ``out/runs``); a top-level function for worker processes."""
    from tqdm import tqdm

    from dpm_ros.experiments.control_experiments import drive, save_run, summary_row
    from dpm_ros.track import load_track

    res = drive(r, in_process, overrides=overrides, log_dir=out / "logs" / f"{r.controller}_mu{r.mu}", progress=progress,
                estimator=estimator)
    save_run(out, r, res)
    tqdm.write(f"{r.controller:>5} μ {r.mu}: {res.laps_completed}/{r.laps} laps, RMSE {res.rmse:.3f} m, "
               f"mean {res.mean_speed:.2f} m/s{' (left the track)' if res.left_track else ''}")
    return summary_row(r, res, load_track(r.track, mu=r.mu))


def run(args: argparse.Namespace) -> int:
    if args.name == "sensing":
        return run_sensing(args)
    from tqdm import tqdm

    from dpm_ros.experiments import control_report as rep
    from dpm_ros.experiments.control_experiments import Run, check_mode, write_results
    from dpm_ros.provenance import command_line, git_commit
    from dpm_ros.track import load_track

    if args.laps < 1:
        raise ValueError("--laps must be ≥ 1")
    if not args.report_only:
        for name in args.controllers or []:
            check_mode(name, args.in_process)
    out = args.out or Path("results") / args.name
    if args.name == "circular":
        ctrls = args.controllers or ["ffnn", "dpm", "dpmr"]
        runs = [Run(c, "circle", mu, args.laps) for mu in (args.mu or [0.65, 0.6, 0.55, 0.5, 0.45, 0.4]) for c in ctrls]
    else:
        ctrls = args.controllers or ["dpm", "dpmr"]
        load_track(args.track)                                   # a bad name fails now, not in a worker
        runs = [Run(c, args.track, None, args.laps) for c in ctrls]
    prov = {"command": command_line(args.argv), "git": git_commit(),
            "mode": "in-process" if args.in_process else "ROS graph, lockstep",
            **({"track": "racetrack"} if args.name == "racetrack" else {})}
    overrides, estimator = split_overrides(args.set, args.in_process)
    if overrides:
        prov["overrides"] = overrides
    if estimator:
        prov["estimator_overrides"] = estimator
    rows = []
    if args.report_only:
        import json

        doc = json.loads((out / "results.json").read_text())
        rows = doc["runs"]
        prov = {k: v for k, v in doc.items() if k != "runs"}
        runs = [Run(r["controller"], r["track"], r["mu"], r["laps_total"]) for r in rows]
    todo = [] if args.report_only else runs
    if args.jobs > 1 and len(todo) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=args.jobs, mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(_drive_and_save, r, args.in_process, overrides, out, False, estimator)
                       for r in todo]
            for fut in tqdm(futures, desc=f"experiment {args.name}", unit="run"):
                rows.append(fut.result())
                write_results(out, rows, prov)
    else:
        for r in tqdm(todo, desc=f"experiment {args.name}", unit="run"):
            rows.append(_drive_and_save(r, args.in_process, overrides, out, progress=True, estimator=estimator))
            write_results(out, rows, prov)     # partial results survive an interrupted run
    figs = []
    notes = args.notes.read_text() if args.notes else ""
    if args.name == "circular":
        track = load_track("circle", mu=0.45)
        mu_fig = 0.45 if any(r.mu == 0.45 for r in runs) else runs[-1].mu
        if rep.plot_trajectories(out, rows, track, mu_fig, out / "trajectories.png"):
            figs.append("trajectories.png")
        if rep.plot_speed_traces(out, rows, mu_fig, out / "speed_and_risk.png"):
            figs.append("speed_and_risk.png")
        title = "Circular track (paper Table I, Fig. 9)"
    else:
        track = load_track(runs[0].track if runs else args.track)
        if rep.plot_trajectories(out, rows, track, None, out / "trajectories.png"):
            figs.append("trajectories.png")
        if rep.plot_speed_traces(out, rows, None, out / "speed_and_risk.png"):
            figs.append("speed_and_risk.png")
        title = f"Race track {track.name}, {track.length:.0f} m, μ 1.0 / 0.4 (paper Figs. 10-11)"
    doc = {"runs": rows, **prov}
    rep.write_readme(out, doc, title, figs, notes)
    print(f"experiment: wrote {out / 'results.json'} and {out / 'README.md'}")
    return 0
