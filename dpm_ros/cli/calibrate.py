"""``dpm-ros calibrate``: DPM-R's C_α,th for your car, from your fitted DPM on your own dry-road bags.

The DPM's Cα,r = F_y,r/α_r is the model's latent quantity, not the tire's physical cornering
stiffness: a datasheet value as threshold makes DPM-R needlessly slow (or blind).  This takes the
``--quantile`` of the model's Cα,r over the dry-road windows at moderate rear slip, so ΔCα ≈ 0 in
normal dry driving, and writes it with the rule and its numbers to ``<model>.calibration.yaml``,
which ``dpm_estimator`` (``dpm-ros up``) then uses; the node's ``c_alpha_threshold`` overrides it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

#: the rule's defaults are CalibrationRule's; not imported here, because dpm_ros.models imports torch
#: and every ``dpm-ros`` command builds this parser
_RULE_DEFAULT = "default: dpm_ros.models.calibration.CalibrationRule"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="DPM-R's C_α,th from a fitted DPM on your dry-road bags",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=Path, required=True, help="the fitted DPM file (e.g. models/my_car/dpm_seed0.pt)")
    p.add_argument("--data", type=Path, nargs="+", required=True,
                   help="dry-road (your highest-friction surface) bag folder(s) of the same car")
    p.add_argument("--quantile", type=float, default=None, help=f"quantile of Cα,r ({_RULE_DEFAULT})")
    p.add_argument("--alpha-min", type=float, default=None, help=f"[rad] lowest |α_r| used ({_RULE_DEFAULT})")
    p.add_argument("--alpha-max", type=float, default=None, help=f"[rad] highest |α_r| used ({_RULE_DEFAULT})")
    p.add_argument("--min-speed", type=float, default=None, help=f"[m/s] lowest vx used ({_RULE_DEFAULT})")
    p.set_defaults(func=run)


def _recorded_by(folder: Path) -> str:
    """The command that recorded ``folder`` (its campaign.yaml), so the calibration can be redone."""
    import yaml

    try:
        doc = yaml.safe_load((folder / "campaign.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return "unknown (no readable campaign.yaml)"
    return str(doc.get("command", "unknown")) if isinstance(doc, dict) else "unknown"


def run(args: argparse.Namespace) -> int:
    from dpm_ros.data.dataset import all_windows
    from dpm_ros.data.recordings import episodes_from_folders
    from dpm_ros.models.calibration import CalibrationRule, calibrate, write_calibration
    from dpm_ros.models.io import load_model
    from dpm_ros.provenance import command_line, git_commit

    given = {"quantile": args.quantile, "alpha_min": args.alpha_min, "alpha_max": args.alpha_max,
             "min_speed": args.min_speed}
    rule = CalibrationRule(**{k: v for k, v in given.items() if v is not None})
    if not args.model.is_file():
        raise ValueError(f"model file {args.model} does not exist")
    model, _ = load_model(args.model)
    if model.config.kind != "dpm":
        raise ValueError(f"{args.model} is an {model.config.kind} model; calibrate needs a DPM")
    windows = all_windows(episodes_from_folders(args.data))
    doc = calibrate(model, windows.history, rule)
    doc.update({"model": str(args.model), "data": [str(d) for d in args.data],
                "data_commands": [_recorded_by(d) for d in args.data],
                "command": command_line(args.argv), "git": git_commit()})
    path = write_calibration(args.model, doc)
    c = doc["c_alpha_rear"]
    print(f"calibrate: C_α,th {doc['c_alpha_threshold']:.0f} N/rad = the {rule.quantile:g}-quantile of the model's "
          f"Cα,r over {doc['windows_used']} of {doc['windows']} windows ({rule.alpha_min}–{rule.alpha_max} rad, "
          f"vx ≥ {rule.min_speed} m/s; median {c['median']:.0f}) -> {path}")
    return 0
