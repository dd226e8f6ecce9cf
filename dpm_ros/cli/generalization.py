"""``dpm-ros generalization --study data-efficiency|friction|speed|closed-loop-quality``: issue [I].

Trains FF-NN and DPM with identical data, budget, early stopping and seeds (``config/training.yaml``,
1 torch thread, one training at a time), evaluates open loop and drives the circle in-process, and
writes ``results.json`` rows and ``README.md`` with plots to ``--out``.  Every trained model and finished
run stays in ``--work``; ``--resume`` picks up where an interrupted run stopped.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def _floats(t: str) -> list[float]:
    return [float(v) for v in t.split(",") if v.strip()]


def _ints(t: str) -> list[int]:
    return [int(v) for v in t.split(",") if v.strip()]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generalization", help="issue [I]: where the DPM's physics prior pays off (4 studies)",
                       description=__doc__)
    p.add_argument("--study", required=True,
                   choices=("data-efficiency", "friction", "speed", "closed-loop-quality"))
    p.add_argument("--data", type=Path, default=Path("bags/train"), help="the training campaign (dpm-ros collect)")
    p.add_argument("--validation", type=Path, default=Path("bags/validation"), help="the validation drive")
    p.add_argument("--out", type=Path, default=Path("results/generalization"))
    p.add_argument("--work", type=Path, default=Path("runs/generalization"),
                   help="trained models and finished runs (default runs/generalization)")
    p.add_argument("--resume", action="store_true", help="reuse the models and runs finished in --work")
    p.add_argument("--seeds", type=_ints, default=None, help="model seeds (default: config/training.yaml's)")
    p.add_argument("--minutes", type=_floats, default=None,
                   help="data-efficiency subset sizes [min] (default 5,10,20,35,70)")
    p.add_argument("--epochs", type=int, default=None, help="epoch budget for both models (default: the config's)")
    p.add_argument("--config", type=Path, default=None, help="training YAML (default config/training.yaml)")
    p.add_argument("--mu", type=_floats, default=None, help="friction study's circle μ (default 0.6,0.5,0.45); "
                   "closed-loop-quality: the replayed runs' μ (default 0.5)")
    p.add_argument("--laps", type=int, default=3, help="circle laps per closed-loop run")
    p.add_argument("--closed-loop-seeds", type=_ints, default=None,
                   help="friction/speed: the seeds whose models drive the circle (default: every seed; "
                        "training and open loop always use every seed)")
    p.add_argument("--samples", type=int, default=None, help="SMPPI K for every controller alike (default: the yaml's)")
    p.add_argument("--replay-steps", type=int, default=300, help="closed-loop-quality: control steps replayed")
    p.add_argument("--notes", type=Path, default=None, help="Markdown appended to the README as 'Notes' (the reading)")
    p.add_argument("--report-only", action="store_true", help="rebuild README and plots from results.json")
    p.set_defaults(func=run)


def settings_text(args, cfg) -> str:
    t = cfg.train
    return (f"Training settings (equal for both models): `{args.config or 'config/training.yaml'}` — batch {t.batch_size}, "
            f"lr {t.lr}, early stopping patience {t.patience} on the 7:3 segment split (split seed {cfg.dataset.seed}), "
            "1 torch thread, epoch budget per study below.  Closed loop: in-process on the circle (R 20 m), SMPPI "
            "settings of `config/smppi_controller.yaml` with the study's overrides for every controller alike "
            "(compile off: the same arithmetic without the 2-core compile wait); DPM-R's C_α,th calibrated per model "
            "by `dpm-ros calibrate`'s rule on the μ = 1 windows of that model's own training episodes.")


def run(args: argparse.Namespace) -> int:
    from dpm_ros.experiments import generalization as g
    from dpm_ros.experiments import generalization_report as rep
    from dpm_ros.experiments.generalization_studies import StudyContext, run_study
    from dpm_ros.models.training_config import load_training_config
    from dpm_ros.provenance import command_line, git_commit

    cfg = g.with_epochs(load_training_config(args.config), args.epochs)
    overrides = {"compile": False, **({"samples": int(args.samples)} if args.samples else {})}
    results = args.out / "results.json"
    doc = rep.load_rows(results)
    if not args.report_only:
        import torch

        from dpm_ros.data.recordings import episodes_from_folders
        from dpm_ros.vehicle.chassis import load_chassis

        if args.laps < 1:
            raise ValueError("--laps must be ≥ 1")
        for folder in (args.data, args.validation):
            if not (folder / "campaign.yaml").is_file():
                raise ValueError(f"{folder}: no campaign.yaml (record it first: make data)")
        torch.set_num_threads(1)
        ctx = StudyContext(train_episodes=episodes_from_folders(args.data, progress=True),
                           validation_episodes=episodes_from_folders(args.validation, progress=True),
                           cfg=cfg, vehicle=load_chassis(None).model_constants(), work=args.work,
                           seeds=args.seeds or list(cfg.seeds),
                           provenance={"command": command_line(args.argv), "git": git_commit()},
                           resume=args.resume, laps=args.laps, controller_overrides=overrides)
        if args.minutes:
            ctx.minutes = list(args.minutes)
        if args.mu:
            ctx.circle_mu = list(args.mu)
        if args.closed_loop_seeds is not None:
            ctx.closed_loop_seeds = list(args.closed_loop_seeds)
        if args.study == "closed-loop-quality":
            from dpm_ros.experiments.generalization_studies import closed_loop_quality

            rows = closed_loop_quality(ctx, mus=args.mu, steps=args.replay_steps)
        else:
            rows = run_study(args.study, ctx)
        doc = rep.merge_rows(doc, args.study, rows, {"command": command_line(args.argv), "git": git_commit(), "epochs": cfg.train.epochs,
                                                     "seeds": ctx.seeds, "controller_overrides": overrides,
                                                     "laps": args.laps, "closed_loop_seeds": ctx.closed_loop_seeds})
        args.out.mkdir(parents=True, exist_ok=True)
        import json

        results.write_text(json.dumps(doc, indent=0))
    notes = args.notes.read_text() if args.notes else ""
    readme = rep.write_report(args.out, doc, settings_text(args, cfg), notes)
    print(f"generalization: {len(doc.get('rows', []))} rows in {results}; {readme}")
    return 0
