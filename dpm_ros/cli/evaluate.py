"""``dpm-ros evaluate``: RMSE/E_max on the test split and the unseen-friction validation drive,
latent tire forces vs ground truth, cornering stiffness, 3 s open-loop error → results folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from dpm_ros.cli.common import add_cache_dir_arg, cache_dir_of


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="evaluate trained models (paper Tables II/III, Figs. 6-8)",
                       description=__doc__)
    p.add_argument("--models", type=Path, nargs="+", required=True,
                   help="model files (several seeds per kind give mean ± std)")
    p.add_argument("--test", type=Path, required=True, help="the training bags (the test split is rebuilt from them)")
    p.add_argument("--validation", type=Path, required=True, help="validation bags (e.g. bags/validation)")
    p.add_argument("--out", type=Path, required=True, help="results folder (e.g. results/estimation)")
    p.add_argument("--notes", type=Path, default=None, help="Markdown file appended to the README as 'Notes'")
    add_cache_dir_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dpm_ros.evaluation.estimation import evaluate
    from dpm_ros.provenance import command_line, git_commit

    prov = {"command": command_line(args.argv), "git": git_commit()}
    if args.notes:
        prov["notes"] = args.notes.read_text()
    cache = cache_dir_of(args)
    res = evaluate(args.models, args.test, args.validation, args.out, cache_dir=cache, provenance=prov)
    for split in ("test", "validation"):
        for kind, v in res[split].items():
            print(f"{split:<10} {kind:<5} " + "  ".join(f"{s} {v[s]['rmse']:.4f}±{v[s]['rmse_std']:.4f}" for s in ("vx", "vy", "r")))
    for axle, v in res.get("latent_fy", {}).items():
        print(f"latent Fy {axle}: nRMSE {100 * v['nrmse']:.1f} %  R² {v['r2']:.3f}")
    print(f"evaluate: wrote {args.out / 'results.json'} and {args.out / 'README.md'}")
    return 0
