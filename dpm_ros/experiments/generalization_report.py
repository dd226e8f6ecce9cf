"""Issue [I]'s report: ``results.json`` rows → tables, PNG plots and a verdict per study in ``README.md``.

Every number in the README is computed here from the rows (mean ± std over seeds); the verdict
sentences are built from the same means, so text and JSON cannot disagree.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

MODELS = ("ffnn", "dpm")
CTRLS = ("ffnn", "dpm", "dpmr")


def load_rows(path: Path) -> dict:
    if path.is_file():
        return json.loads(path.read_text())
    return {"rows": [], "studies": {}}


def merge_rows(doc: dict, study: str, rows: list[dict], provenance: dict) -> dict:
    """``doc`` with ``study``'s rows replaced by ``rows`` and its command recorded."""
    doc["rows"] = [r for r in doc.get("rows", []) if r["experiment"] != study] + rows
    doc.setdefault("studies", {})[study] = provenance
    return doc


def _stats(rows, **match) -> tuple[float, float, int]:
    vals = [r["value"] for r in rows if r["value"] is not None and all(r.get(k) == v for k, v in match.items())]
    if not vals:
        return float("nan"), float("nan"), 0
    return float(np.mean(vals)), float(np.std(vals)), len(vals)


def _fmt(m: float, s: float, n: int, digits: int = 4) -> str:
    if n == 0 or not np.isfinite(m):
        return "–"
    return f"{m:.{digits}f} ± {s:.{digits}f}" if n > 1 else f"{m:.{digits}f}"


def _rows(doc, study):
    return [r for r in doc.get("rows", []) if r["experiment"] == study]


# ---------------------------------------------------------------- data efficiency
DE_METRICS = [("validation", "rmse_vx", "val. vx [m/s]"), ("validation", "rmse_vy", "val. vy [m/s]"),
              ("validation", "rmse_r", "val. r [rad/s]"), ("validation", "open_loop_1s_vy", "1 s vy"),
              ("validation", "open_loop_3s_vy", "3 s vy"), ("validation", "open_loop_3s_r", "3 s r"),
              ("validation", "latent_fy_front_nrmse", "Fy,f nRMSE"), ("validation", "latent_fy_rear_nrmse", "Fy,r nRMSE")]


def data_efficiency_section(doc, out: Path) -> str:
    rows = _rows(doc, "data-efficiency")
    if not rows:
        return ""
    minutes = sorted({r["data_minutes"] for r in rows if r["data_minutes"] is not None})
    seeds = sorted({r["seed"] for r in rows})
    head = "| minutes | model | " + " | ".join(lab for _, _, lab in DE_METRICS) + " |"
    lines = [head, "|" + "---|" * (2 + len(DE_METRICS))]
    for m in minutes:
        for k in MODELS:
            cells = [_fmt(*_stats(rows, data_minutes=m, model=k, eval=e, metric=met)) for e, met, _ in DE_METRICS]
            lines.append(f"| {m:.1f} | {k} | " + " | ".join(cells) + " |")
    png = _plot_data_efficiency(rows, minutes, out / "data_efficiency.png")
    verdict = _verdict_data_efficiency(rows, minutes)
    seeds_txt = ", ".join(str(s) for s in seeds)
    return (f"## 1. Data efficiency\n\nNested episode subsets of the campaign (seed s orders the episodes; "
            f"each subset is a prefix, the same for FF-NN and DPM), seeds {seeds_txt}; mean ± std over "
            f"seeds of the validation drive (one-step RMSE, open-loop RMSE after 1 and 3 s, latent-force "
            f"nRMSE against the simulator's ground truth; DPM only).\n\n" + "\n".join(lines) +
            (f"\n\n![error vs data size]({png.name})\n" if png else "\n") + f"\n**Verdict.** {verdict}\n")


def _plot_data_efficiency(rows, minutes, path: Path) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    panels = [("rmse_vy", "validation vy RMSE [m/s]"), ("rmse_r", "validation r RMSE [rad/s]"),
              ("open_loop_3s_vy", "open-loop vy RMSE after 3 s [m/s]"), ("latent_fy_rear_nrmse", "DPM latent Fy,r nRMSE")]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6))
    for ax, (met, title) in zip(axes, panels):
        for k, c in zip(MODELS, ("tab:orange", "tab:blue")):
            st = [_stats(rows, data_minutes=m, model=k, eval="validation", metric=met) for m in minutes]
            mean = np.array([s[0] for s in st])
            std = np.array([s[1] for s in st])
            if np.all(~np.isfinite(mean)):
                continue
            ax.errorbar(minutes, mean, yerr=std, marker="o", capsize=3, color=c, label=k.upper().replace("FFNN", "FF-NN"))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(minutes)
        ax.set_xticklabels([f"{m:.0f}" for m in minutes])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("training data [min]")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _winner(a: float, b: float, names=("FF-NN", "DPM")) -> str:
    if not (np.isfinite(a) and np.isfinite(b)):
        return "n/a"
    lo, hi = (names[0], names[1]) if a < b else (names[1], names[0])
    return f"{lo} lower ({min(a, b):.4f} vs {max(a, b):.4f}, {max(a, b) / min(a, b):.2f}×)"


def _verdict_data_efficiency(rows, minutes) -> str:
    parts = []
    for met, lab in (("rmse_vy", "one-step vy"), ("rmse_r", "one-step r"), ("open_loop_3s_vy", "3 s open-loop vy")):
        wins = []
        for m in minutes:
            f = _stats(rows, data_minutes=m, model="ffnn", eval="validation", metric=met)[0]
            d = _stats(rows, data_minutes=m, model="dpm", eval="validation", metric=met)[0]
            if np.isfinite(f) and np.isfinite(d):
                wins.append((m, "DPM" if d < f else "FF-NN", f / d))
        if wins:
            dpm_at = [f"{m:.1f}" for m, w, _ in wins if w == "DPM"]
            txt = ", ".join(f"{m:.1f} min {r:.2f}×" for m, _, r in wins)
            parts.append(f"{lab}: the DPM is lower at {', '.join(dpm_at) + ' min' if dpm_at else 'no size'} "
                         f"(FF-NN/DPM error ratio {txt})")
    small, large = min(minutes), max(minutes)
    lat = [_stats(rows, data_minutes=m, model="dpm", eval="validation", metric="latent_fy_rear_nrmse")[0]
           for m in (small, large)]
    if all(np.isfinite(lat)):
        parts.append(f"the DPM's latent rear force nRMSE is {lat[0]:.3f} at {small:.1f} min and {lat[1]:.3f} at "
                     f"{large:.1f} min")
    return "; ".join(parts) + "." if parts else "no rows yet."


# ---------------------------------------------------------------- friction / speed: open-loop bars + closed loop
def _eval_table(rows, conditions: list[str], evals: list[str], metrics: list[tuple[str, str]]) -> str:
    head = "| eval | trained on | model | " + " | ".join(lab for _, lab in metrics) + " |"
    lines = [head, "|" + "---|" * (3 + len(metrics))]
    for e in evals:
        for c in conditions:
            for k in MODELS:
                cells = [_fmt(*_stats(rows, condition=c, model=k, eval=e, metric=m)) for m, _ in metrics]
                if all(x == "–" for x in cells):
                    continue
                lines.append(f"| {e} | {c} | {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _closed_loop_table(rows, condition: str) -> tuple[str, list[float]]:
    cl = [r for r in rows if r["eval"].startswith("circle_mu") and r.get("condition") == condition]
    mus = sorted({float(r["eval"][len("circle_mu"):]) for r in cl}, reverse=True)
    lines = ["| μ | controller | laps (sum over seeds) | runs in lane | RMSE [m] | mean speed [m/s] | % of limit |",
             "|---|---|---|---|---|---|---|"]
    for mu in mus:
        ev = f"circle_mu{mu:g}"
        for c in CTRLS:
            laps = [r["value"] for r in cl if r["eval"] == ev and r["model"] == c and r["metric"] == "laps_completed"]
            tot = [r["value"] for r in cl if r["eval"] == ev and r["model"] == c and r["metric"] == "laps_total"]
            left = [r["value"] for r in cl if r["eval"] == ev and r["model"] == c and r["metric"] == "left_track"]
            if not laps:
                continue
            lines.append(f"| {mu:g} | {c} | {sum(laps):.0f}/{sum(tot):.0f} | {sum(1 for v in left if not v)}/{len(left)} | "
                         f"{_fmt(*_stats(cl, eval=ev, model=c, metric='rmse'), digits=2)} | "
                         f"{_fmt(*_stats(cl, eval=ev, model=c, metric='mean_speed'), digits=2)} | "
                         f"{_fmt(*_stats(cl, eval=ev, model=c, metric='mean_speed_ratio'), digits=2)} |")
    return "\n".join(lines), mus


def _plot_bars(rows, conditions, evals, metric, title: str, path: Path) -> Path | None:
    """Grouped bars (mean ± std over seeds) per eval set and training condition; one panel per metric."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    metrics = [metric] if isinstance(metric, str) else list(metric)
    groups = [(c, k) for c in conditions for k in MODELS]
    import matplotlib.cm as cm

    shade = [0.85 - 0.55 * i / max(1, len(conditions) - 1) for i in range(len(conditions))]   # dark: first
    colors = {"ffnn": [cm.Oranges(v) for v in shade], "dpm": [cm.Blues(v) for v in shade]}
    width = max(6.0, 1.4 * len(evals), 2.0 + 0.3 * len(groups) * len(evals))
    fig, axes = plt.subplots(len(metrics), 1, figsize=(width, 3.3 * len(metrics)), squeeze=False)
    w = 0.8 / len(groups)
    for ax, met in zip(axes[:, 0], metrics):
        for gi, (c, k) in enumerate(groups):
            st = [_stats(rows, condition=c, model=k, eval=e, metric=met) for e in evals]
            x = np.arange(len(evals)) + (gi - (len(groups) - 1) / 2) * w
            ax.bar(x, [s[0] for s in st], w, yerr=[s[1] for s in st], capsize=2,
                   color=colors[k][conditions.index(c)], edgecolor="k", linewidth=0.4,
                   label=f"{'FF-NN' if k == 'ffnn' else 'DPM'}, {c}")
        ax.set_xticks(np.arange(len(evals)))
        ax.set_xticklabels(evals, rotation=20, ha="right", fontsize=8)
        ax.set_ylabel(met, fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].set_title(title, fontsize=9)
    axes[0, 0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_laps(rows, condition: str, path: Path, title: str) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    cl = [r for r in rows if r["eval"].startswith("circle_mu") and r.get("condition") == condition]
    mus = sorted({float(r["eval"][len("circle_mu"):]) for r in cl}, reverse=True)
    if not mus:
        return None
    fig, ax = plt.subplots(figsize=(6, 3.4))
    w = 0.27
    for ci, (c, col) in enumerate(zip(CTRLS, ("tab:orange", "tab:blue", "tab:green"))):
        vals, tots = [], []
        for mu in mus:
            ev = f"circle_mu{mu:g}"
            vals.append(sum(r["value"] for r in cl if r["eval"] == ev and r["model"] == c and r["metric"] == "laps_completed"))
            tots.append(sum(r["value"] for r in cl if r["eval"] == ev and r["model"] == c and r["metric"] == "laps_total"))
        ax.bar(np.arange(len(mus)) + (ci - 1) * w, vals, w, color=col, label=c.upper().replace("FFNN", "FF-NN"))
        for i, (v, t) in enumerate(zip(vals, tots)):
            ax.text(i + (ci - 1) * w, v, f"{v:.0f}/{t:.0f}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(np.arange(len(mus)))
    ax.set_xticklabels([f"μ {m:g}" for m in mus])
    ax.set_ylabel("laps completed (all seeds)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _restricted_verdict(rows, restricted: str, full: str | None, evals: list[str], label: str) -> str:
    parts = []
    for e in evals:
        for met in ("rmse_vy", "open_loop_3s_vy"):
            f = _stats(rows, condition=restricted, model="ffnn", eval=e, metric=met)[0]
            d = _stats(rows, condition=restricted, model="dpm", eval=e, metric=met)[0]
            if np.isfinite(f) and np.isfinite(d):
                parts.append(f"{e} {met}: {_winner(f, d)}")
    cl = [r for r in rows if r["eval"].startswith("circle_mu") and r.get("condition") == restricted]
    for ev in sorted({r["eval"] for r in cl}, reverse=True):
        laps = {c: (sum(r["value"] for r in cl if r["eval"] == ev and r["model"] == c and r["metric"] == "laps_completed"),
                    sum(r["value"] for r in cl if r["eval"] == ev and r["model"] == c and r["metric"] == "laps_total"))
                for c in CTRLS}
        laps = {c: v for c, v in laps.items() if v[1] > 0}
        if laps:
            parts.append(f"circle {ev[len('circle_'):]}: " + ", ".join(f"{c} {a:.0f}/{t:.0f} laps" for c, (a, t) in laps.items()))
    return f"Trained on {label}: " + "; ".join(parts) + "." if parts else "no rows yet."


def extrapolation_section(doc, out: Path, study: str) -> str:
    rows = _rows(doc, study)
    if not rows:
        return ""
    restricted = {"friction": "mu>=0.7", "speed": "v<=30kmh_no_high_speed_slide"}[study]
    full = sorted({r.get("condition") for r in rows if str(r.get("condition", "")).startswith("all_")})
    fulls = sorted({c.rsplit("_order", 1)[0] for c in full})
    # one "full" label over its per-seed orders
    for r in rows:
        c = str(r.get("condition", ""))
        if c.startswith("all_"):
            r["condition"] = c.rsplit("_order", 1)[0]
    conditions = [restricted] + fulls
    evals = sorted({r["eval"] for r in rows if r["metric"] == "rmse_vy"})
    mets = [("rmse_vx", "vx"), ("rmse_vy", "vy"), ("rmse_r", "r"), ("open_loop_3s_vy", "3 s vy"),
            ("open_loop_3s_r", "3 s r"), ("latent_fy_rear_nrmse", "Fy,r nRMSE")]
    table = _eval_table(rows, conditions, evals, mets)
    title = {"friction": "2. Friction extrapolation (trained on μ ≥ 0.7)",
             "speed": "3. Speed / excitation extrapolation (trained without high-speed and slide maneuvers, vx ≤ 30 km/h)"}[study]
    bars = _plot_bars(rows, conditions, evals, ["rmse_vy", "open_loop_3s_vy"],
                      f"{title}: one-step and 3 s open-loop vy RMSE [m/s]", out / f"{study}_bars.png")
    cl_table, _ = _closed_loop_table(rows, restricted)
    laps = _plot_laps(rows, restricted, out / f"{study}_closed_loop_laps.png", f"circle, models trained on {restricted}")
    label = {"friction": "μ ≥ 0.7 only", "speed": "zig-zag and random maneuvers cut to vx ≤ 30 km/h"}[study]
    verdict = _restricted_verdict(rows, restricted, fulls[0] if fulls else None,
                                  [e for e in evals if e != "validation"], label)
    seeds = sorted({r["seed"] for r in rows if r["seed"] is not None})
    txt = (f"## {title}\n\nSeeds {', '.join(map(str, seeds))}; '{restricted}' is the restricted training set, "
           f"{', '.join(fulls)} the whole campaign (reference, the data-efficiency study's models).  One-step RMSE "
           f"and open-loop RMSE after 3 s (mean ± std over seeds):\n\n{table}\n")
    if bars:
        txt += f"\n![per-eval bars]({bars.name})\n"
    txt += f"\nClosed loop on the circle (R 20 m), models trained on {restricted}:\n\n{cl_table}\n"
    if laps:
        txt += f"\n![closed-loop laps]({laps.name})\n"
    return txt + f"\n**Verdict.** {verdict}\n"


# ---------------------------------------------------------------- closed-loop model quality
def quality_section(doc, out: Path) -> str:
    rows = _rows(doc, "closed-loop-quality")
    if not rows:
        return ""
    for r in rows:
        c = str(r.get("condition", ""))
        if c.startswith("all_"):
            r["condition"] = c.rsplit("_order", 1)[0]
    def _order(c):
        try:
            if str(c).startswith("all_"):
                return (0, float(str(c)[4:].split("min")[0]), "")   # all_<minutes>min first, by size
        except ValueError:
            pass
        return (1, 0.0, str(c))

    conds = sorted({r.get("condition") for r in rows}, key=_order)
    evals = sorted({r["eval"] for r in rows})
    mets = [("sampled_vy_1s", "vy 1 s"), ("sampled_vy_3s", "vy 3 s"), ("sampled_r_3s", "r 3 s"),
            ("sampled_pos_1s", "pos 1 s [m]"), ("sampled_pos_3s", "pos 3 s [m]")]
    lines = ["| replay | trained on | model | " + " | ".join(lab for _, lab in mets) + " |", "|" + "---|" * (3 + len(mets))]
    for e in evals:
        for c in conds:
            for k in MODELS:
                cells = [_fmt(*_stats(rows, eval=e, condition=c, model=k, metric=m), digits=3) for m, _ in mets]
                if all(x == "–" for x in cells):
                    continue
                lines.append(f"| {e} | {c} | {k} | " + " | ".join(cells) + " |")
    bars = _plot_bars(rows, [c for c in conds if c], evals, "sampled_pos_3s",
                      "position error after 3 s on SMPPI's sampled sequences", out / "closed_loop_quality.png")
    parts = []
    for e in evals:
        for c in conds:
            f = _stats(rows, eval=e, condition=c, model="ffnn", metric="sampled_pos_3s")[0]
            d = _stats(rows, eval=e, condition=c, model="dpm", metric="sampled_pos_3s")[0]
            if np.isfinite(f) and np.isfinite(d):
                parts.append(f"{e[len('smppi_samples_'):]}, trained on {c}: {_winner(f, d)}")
    n = max((r.get("rollouts", 0) for r in rows), default=0)
    return ("## 4. Closed-loop model quality\n\nA circle run of the shipped DPM controller is replayed; along it, "
            "the action sequences SMPPI samples at a state (same generator state, noise and clamps) are driven on a "
            f"copy of the true simulator and rolled out by every model from the same history ({n} rollouts per "
            "model and replay).  RMSE after 1 and 3 s (mean ± std over seeds):\n\n" + "\n".join(lines) +
            (f"\n\n![sampled-rollout errors]({bars.name})\n" if bars else "\n") +
            "\n**Verdict.** Position error after 3 s on SMPPI's samples: " + ("; ".join(parts) if parts else "n/a") + ".\n")


def write_report(out: Path, doc: dict, settings_text: str, notes: str = "") -> Path:
    import copy

    out.mkdir(parents=True, exist_ok=True)
    d = copy.deepcopy(doc)
    cmds = "\n".join(f"{v.get('command', '')}" for _, v in sorted(d.get("studies", {}).items()))
    sections = [data_efficiency_section(d, out), extrapolation_section(d, out, "friction"),
                extrapolation_section(d, out, "speed"), quality_section(d, out)]
    done = sorted(d.get("studies", {}))
    per = "\n".join(f"- `{k}`: epoch budget {v.get('epochs')}, seeds {v.get('seeds')}, circle laps per run {v.get('laps')}"
                    + (f", circle driven by seeds {v['closed_loop_seeds']} only" if v.get("closed_loop_seeds") is not None else "")
                    + f", controller overrides {v.get('controller_overrides')}, git {v.get('git')}"
                    for k, v in sorted(d.get("studies", {}).items()))
    text = ("# Generalization study: when does the physics prior pay off? (issue [I])\n\n"
            "Produced by the commands below (`results.json`: one row per {experiment, model, seed, data_minutes, "
            "train_mu, eval, metric, value}; the work folder with every trained model and finished run is "
            "`--work`, resumable with `--resume`).\n\n```bash\n" + cmds + "\n```\n\n"
            f"Studies in this folder: {', '.join(done) if done else 'none'}.\n\n{settings_text}\n\n{per}\n\n" +
            "\n".join(s for s in sections if s) + (f"\n## Notes\n\n{notes.strip()}\n" if notes.strip() else ""))
    path = out / "README.md"
    path.write_text(text)
    return path
