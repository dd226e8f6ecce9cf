"""Issue [F] acceptance "Table I unchanged": DPM-R rerun at the pre-calibration C_α,th against the
committed Table I from before the calibration (commit eb63f03^), and against today's calibrated one.

usage: python results/circular/f_unchanged_compare.py RERUN/results.json > results/circular/f_unchanged_table.md
(RERUN: the --out of ``dpm-ros experiment circular --in-process --controllers dpmr --laps 10
--set dpm_estimator.c_alpha_threshold=110000``; the old rows come from git.)
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

OLD_COMMIT = "eb63f03^"          # the last Table I at C_α,th 110 000 N/rad (eb63f03 recalibrated it)
FIELDS = ("laps_completed", "left_track", "rmse", "mean_speed", "mean_speed_ratio", "steps")


#: floats equal to this relative difference: the same drive (the RMSE's float sum may round in its last bit)
REL = 1e-12


def _equal(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return abs(a - b) <= REL * max(abs(a), abs(b))
    return a == b


def rows(doc: dict) -> dict[float, dict]:
    return {r["mu"]: r for r in doc["runs"] if r["controller"] == "dpmr"}


def main(argv: list[str]) -> int:
    rerun = json.loads(Path(argv[0]).read_text())
    root = Path(__file__).resolve().parents[2]
    old = json.loads(subprocess.run(["git", "show", f"{OLD_COMMIT}:results/circular/results.json"], cwd=root,
                                    check=True, capture_output=True, text=True).stdout)
    now = json.loads((root / "results/circular/results.json").read_text())
    new, before, calibrated = rows(rerun), rows(old), rows(now)
    print("| μ | laps (rerun / old) | RMSE [m] rerun | RMSE [m] old | mean speed [m/s] rerun | old | steps rerun / old "
          "| identical | calibrated today: RMSE, speed |")
    print("|---|---|---|---|---|---|---|---|---|")
    same_all, worst = True, 0.0
    for mu in sorted(new, reverse=True):
        a, b, c = new[mu], before.get(mu), calibrated.get(mu)
        same = b is not None and all(_equal(a[f], b[f]) for f in FIELDS)
        same_all &= same
        if b is not None:
            worst = max(worst, max(abs(a[f] - b[f]) / max(abs(b[f]), 1e-300) for f in ("rmse", "mean_speed")))
        print(f"| {mu} | {a['laps_completed']}/{a['laps_total']} / {b['laps_completed'] if b else '—'} "
              f"| {a['rmse']:.6f} | {b['rmse']:.6f} | {a['mean_speed']:.6f} | {b['mean_speed']:.6f} "
              f"| {a['steps']} / {b['steps']} | {'yes' if same else 'NO'} "
              f"| {c['rmse']:.3f} m, {c['mean_speed']:.2f} m/s |" if b and c else f"| {mu} | missing in the old table |")
    missing = sorted(set(before) - set(new), reverse=True)
    print()
    print(f"μ levels rerun: {', '.join(str(m) for m in sorted(new, reverse=True))}"
          + (f"; not rerun: {', '.join(str(m) for m in missing)}" if missing else "; all six")
          + f".  Every rerun row equal to the old one ({', '.join(FIELDS)}; floats to a relative {REL:g}): "
          + f"{'yes' if same_all else 'NO'}; largest relative difference of RMSE / mean speed {worst:.1e}.")
    return 0 if same_all else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
