"""Why DPM-R's ΔCα fires on dry road on the toy: the fitted DPM's Cα,r against the rear slip |α_r|.

Reads a BYOV run's model and recordings (``byov_results.py --work``), bins the model's latent
Cα,r = F_y,r/α_r by |α_r| on each surface, shows the share of windows below C_α,th (ΔCα > 0), the
toy's own Fiala secant stiffness F_y/tan α at the same slips (what the model should find), and
the rear slip the circle (R = 20 m) asks for at each speed on dry road.  No ROS.

    .venv/bin/python test/external/byov_slip_stiffness.py --work /tmp/byov/work --out results/external/slip_stiffness.md
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
BINS = (0.0, 0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.07, 0.1, 0.2)


def _toy():
    spec = importlib.util.spec_from_file_location("toy_simulator", HERE / "toy_simulator.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", type=Path, required=True, help="byov_results.py's --work folder")
    ap.add_argument("--out", type=Path, required=True, help="markdown file")
    ap.add_argument("--wet-mu", type=float, default=0.4)
    args = ap.parse_args(argv)
    import torch
    import yaml

    from dpm_ros.data.dataset import all_windows
    from dpm_ros.data.recordings import episodes_from_folders
    from dpm_ros.models.io import load_model
    from dpm_ros.provenance import command_line, git_commit

    model_path = args.work / "models" / "my_car" / "dpm.pt"
    model, _ = load_model(model_path)
    model.eval()
    th = float(yaml.safe_load(model_path.with_name("dpm.calibration.yaml").read_text())["c_alpha_threshold"])
    toy = _toy()
    p = toy.CarParams()
    lines = ["# The fitted DPM's rear stiffness against the rear slip (toy simulator)", "",
             f"Command: `{command_line(sys.argv[1:] if argv is None else argv, prog='python byov_slip_stiffness.py')}` "
             f"at `{git_commit()}`; C_α,th = {th:.0f} N/rad (the run's calibration).", ""]
    for surface, mu in (("dry", 1.0), ("wet", args.wet_mu)):
        w = all_windows(episodes_from_folders([args.work / "bags" / f"my_car_{surface}"]))
        with torch.no_grad():
            lat = model.latent(torch.as_tensor(w.history, dtype=torch.float32))
        c = lat.c_alpha_rear.double().numpy()
        a = np.abs(lat.alpha_rear.double().numpy())
        vx = np.asarray(w.history[:, 0, 0], dtype=np.float64)
        fmax = mu * p.fz_rear
        lines += [f"## {surface} (μ {mu:g}), {len(c)} windows, vx ≥ 3 m/s", "",
                  "| \\|α_r\\| [rad] | windows | model Cα,r p10 / p50 / p90 [N/rad] | below C_α,th | "
                  "toy F_y/tan α at the bin's middle [N/rad] |", "|---|---|---|---|---|"]
        for lo, hi in zip(BINS, BINS[1:]):
            m = (a >= lo) & (a < hi) & (vx >= 3.0) & np.isfinite(c)
            if m.sum() < 5:
                continue
            mid = 0.5 * (lo + hi)
            lines.append(f"| {lo:.3f}–{hi:.3f} | {int(m.sum())} | " + " / ".join(
                f"{x:.0f}" for x in np.percentile(c[m], [10, 50, 90])) + f" | {100 * np.mean(c[m] < th):.0f} % | "
                f"{toy.fiala(mid, p.cr, fmax) / math.tan(mid):.0f} |")
        lines.append("")
    lines += ["## The rear slip the circle (R = 20 m) asks for on dry road (toy, steady state)", "",
              "| speed [m/s] | F_y,r [N] | α_r [rad] | toy F_y/tan α [N/rad] |", "|---|---|---|---|"]
    for v in (7.0, 8.0, 9.0, 10.0, 11.11):
        fy = p.mass * v * v / 20.0 * p.lf / p.wheelbase
        al = next(x for x in np.arange(1e-4, 0.3, 1e-4) if toy.fiala(x, p.cr, p.fz_rear) >= fy)
        lines.append(f"| {v:.2f} | {fy:.0f} | {al:.4f} | {fy / math.tan(al):.0f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
