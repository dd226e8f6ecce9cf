"""``dpm-ros train``: fit the FF-NN and/or the DPM to bags, with the same settings for both.

Settings come from ``config/training.yaml`` (``--config``); flags override it.  One model and
seed: ``--out`` is the model file.  Several (``--model ffnn,dpm --seeds 0,1,2``): ``--out`` is a
folder that receives ``<model>_seed<N>.pt`` each.  Every model file gets a ``.json`` training log
next to it, and the folder a ``learning_curves.png`` (test RMSE per epoch, like the paper's Fig. 6).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from dpm_ros.cli.common import add_cache_dir_arg, cache_dir_of


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v.strip()]


def _kinds(text: str) -> list[str]:
    kinds = [v.strip() for v in text.split(",") if v.strip()]
    bad = [k for k in kinds if k not in ("ffnn", "dpm")]
    if bad or not kinds:
        raise argparse.ArgumentTypeError(f"models are ffnn and/or dpm, got {text!r}")
    return kinds


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the FF-NN and/or DPM on recorded bags", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=_kinds, required=True, help="ffnn, dpm or ffnn,dpm")
    p.add_argument("--data", type=Path, nargs="+", required=True,
                   help="folder(s) of training bags (e.g. bags/train, or one recording per road surface: "
                        "bags/dry bags/wet); each is read with its own campaign.yaml")
    p.add_argument("--out", type=Path, required=True, help="model file (one run) or folder (several)")
    p.add_argument("--config", type=Path, default=None, help="training YAML (default: config/training.yaml)")
    p.add_argument("--vehicle", type=Path, default=None, help="vehicle YAML for m, Iz, lf, lr, Fz split: the full config/vehicle.yaml (default) or "
                   "chassis + steering blocks only (your car, e.g. config/vehicles/example_car.yaml)")
    p.add_argument("--seeds", type=_ints, default=None, help="comma-separated seeds (default: the config's first)")
    p.add_argument("--epochs", type=int, default=None, help="epoch budget (overrides the config)")
    p.add_argument("--hidden", type=_ints, default=None, help="hidden widths, e.g. 64,64,64")
    p.add_argument("--no-physics-guard", action="store_true", help="DPM: unbounded Pacejka coefficients")
    p.add_argument("--steering", choices=("command", "learned_lag", "rate_limited"), default=None, help="DPM: δ of the physics layers")
    p.add_argument("--substeps", type=int, default=None, help="DPM: Euler sub-steps of the bicycle layer")
    p.add_argument("--relaxation", choices=("on", "off"), default=None, help="DPM: transient tire slip")
    p.add_argument("--tire-model", choices=("free", "friction_scaled"), default=None,
                   help="DPM: per-sample B, C, D, E (free, the paper) or a friction level on one learned curve")
    p.add_argument("--label", default=None,
                   help="name of this variant in file names and results (default: the model kind)")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    add_cache_dir_arg(p)
    p.set_defaults(func=run)


def _apply_overrides(cfg, args):
    model, dpm, train = dict(cfg.model), dict(cfg.dpm), cfg.train
    if args.hidden:
        model["hidden"] = list(args.hidden)
    if args.no_physics_guard:
        dpm["physics_guard"] = False
    if args.steering:
        dpm["steering"] = args.steering
    if args.substeps is not None:
        dpm["substeps"] = args.substeps
    if args.relaxation is not None:
        dpm["relaxation"] = args.relaxation == "on"
    if args.tire_model:
        dpm["tire_model"] = args.tire_model
    if args.epochs is not None:
        train = replace(train, epochs=args.epochs)
    return replace(cfg, model=model, dpm=dpm, train=train)


def run(args: argparse.Namespace) -> int:
    from dpm_ros.data.recordings import dataset_from_folders
    from dpm_ros.evaluation.plots import plot_learning_curves
    from dpm_ros.models.train_run import run_training
    from dpm_ros.models.training_config import load_training_config
    from dpm_ros.provenance import command_line, git_commit
    from dpm_ros.vehicle.chassis import load_chassis

    cfg = _apply_overrides(load_training_config(args.config), args)
    seeds = args.seeds if args.seeds else [cfg.seeds[0]]
    vehicle = load_chassis(args.vehicle).model_constants()
    for kind in args.model:     # fail on bad settings before the data is read
        cfg.model_config(kind, vehicle)
    cache = cache_dir_of(args)
    data = dataset_from_folders(args.data, cfg.dataset, cache_dir=cache, progress=True)
    print(f"train: {len(data.train)} train / {len(data.test)} test samples from {len(data.episode_names)} episodes")
    runs = [(k, s) for k in args.model for s in seeds]
    single = len(runs) == 1 and args.out.suffix == ".pt"
    folder = args.out.parent if single else args.out
    folder.mkdir(parents=True, exist_ok=True)
    if args.label and len(args.model) > 1:
        raise ValueError("--label names one model kind; train the kinds separately")
    prov = {"command": command_line(args.argv), "git": git_commit(), "data": " ".join(str(d) for d in args.data)}
    logs = []
    for kind, seed in runs:
        label = args.label or kind
        out = args.out if single else folder / f"{label}_seed{seed}.pt"
        res = run_training(kind, seed, data, cfg, vehicle, out, {**prov, "label": label}, threads=args.threads, device=args.device)
        best = res.curve[res.best_epoch]["test_rmse"]
        print(f"train: {out}  best epoch {res.best_epoch}  test RMSE vx {best['vx']:.4f} vy {best['vy']:.4f} "
              f"r {best['r']:.4f}  ({res.seconds:.0f} s)")
        logs.append(out.with_suffix(".json"))
    png = plot_learning_curves(logs, folder / "learning_curves.png")
    print(f"train: learning curves -> {png}")
    return 0
