"""The link-cut drive of ``dpm-ros bench multihost`` as one PNG: speed and DPM-R's v_ref, ΔCα, and the
distance to the lane's centre line, with the outage shaded (sim time).

Input: the cut run's ``drive.csv`` and ``timeline.csv`` (copied next to the benchmark's JSON, in
``link_cut/``) and the JSON's ``link_cut`` block.  Rerun::

    python -m dpm_ros.experiments.multihost_plot results/multihost/multihost.json
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def plot_link_cut(folder: Path, report: dict, out: Path, track: str = "circle") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from dpm_ros.track import load_track

    drive = _rows(folder / "drive.csv")
    timeline = _rows(folder / "timeline.csv")
    t = np.array([float(r["t"]) for r in drive])
    plans = [r for r in timeline if r["kind"] == "plan"]
    est = [r for r in timeline if r["kind"] == "estimate"]
    tr = load_track(track)
    line = np.asarray(tr.centerline)
    xy = np.array([[float(r["x"]), float(r["y"])] for r in drive])
    off = np.min(np.linalg.norm(xy[:, None, :] - line[None, :, :], axis=2), axis=1)
    t0, t1 = report.get("t_sim_down"), report.get("t_sim_up")

    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax[0].plot(t, [float(r["vx"]) for r in drive], label="speed vx")
    ax[0].plot(t, [float(r["v_des"]) for r in drive], label="v_des in effect", lw=0.8)
    ax[0].plot([float(p["stamp_s"]) for p in plans], [float(p["v_ref"]) for p in plans], ".", ms=3,
               label="DPM-R v_ref of each plan")
    ax[0].set_ylabel("m/s")
    ax[1].plot([float(e["stamp_s"]) for e in est], [float(e["delta_c_alpha"]) for e in est], ".", ms=3,
               label="ΔCα estimates")
    held = [i for i, p in enumerate(plans) if i and float(p["risk_held"]) > float(plans[i - 1]["risk_held"])]
    ax[1].plot([float(plans[i]["stamp_s"]) for i in held], [float(plans[i]["delta_c_alpha"]) for i in held],
               "x", color="C3", label="ΔCα held by a plan after the cut")
    ax[1].set_ylabel("N/rad")
    ax[2].plot(t, off, label="distance to the centre line")
    if tr.width is not None:
        ax[2].axhline(0.5 * tr.width, color="k", ls="--", lw=0.8, label="lane edge")
    ax[2].set_ylabel("m")
    ax[2].set_xlabel("sim time [s]")
    for a in ax:
        if t0 is not None and t1 is not None and math.isfinite(t0) and math.isfinite(t1):
            a.axvspan(t0, t1, color="0.85", label="link down")
        a.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(f"link cut {report.get('down_s', math.nan):.2f} s wall: recovered "
                 f"{bool(report.get('recovered'))}, in the lane {report.get('sim_s_after_up', math.nan):.1f} s after")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m dpm_ros.experiments.multihost_plot MULTIHOST.json", file=sys.stderr)
        return 2
    path = Path(argv[0])
    try:
        doc = json.loads(path.read_text())
        report = doc["link_cut"]
        track = doc["settings"]["cut"]["track"]
    except (OSError, ValueError, KeyError) as err:
        print(f"multihost_plot: {path}: {err}", file=sys.stderr)
        return 2
    out = plot_link_cut(path.parent / "link_cut", report, path.parent / "link_cut.png", track)
    print(f"multihost_plot: wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
