"""Draw a track (centre line, lane edges, friction patches shaded by μ) for reports and debugging.

Uses ``matplotlib.figure.Figure`` directly when no axes are given, so it works headless (Agg) and
never touches pyplot's global state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dpm_ros.track.track import Track


def _edges(track: Track) -> tuple[np.ndarray, np.ndarray]:
    """Left and right lane edges of a closed centre line (rows repeat the first point to close)."""
    c = track.centerline
    tan = np.roll(c, -1, axis=0) - np.roll(c, 1, axis=0)
    tan /= np.hypot(tan[:, 0], tan[:, 1])[:, None]
    nrm = np.column_stack([-tan[:, 1], tan[:, 0]])
    half = 0.5 * float(track.width)
    left, right = c + half * nrm, c - half * nrm
    return np.vstack([left, left[:1]]), np.vstack([right, right[:1]])


def plot_track(track: Track, ax: Any = None, cmap: str = "viridis_r", colorbar: bool = True) -> Any:
    """Draw ``track`` on ``ax`` (a new figure's axes if None) and return the axes.

    Args:
        track: the track to draw.
        ax: matplotlib axes; if None a standalone ``Figure`` is created (save it with
            ``ax.figure.savefig(path)``).
        cmap: colormap for μ of the friction patches (colour range 0..max(1, μ_max)).
        colorbar: add a μ colourbar when there are patches.

    Returns:
        The axes drawn on.
    """
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    if ax is None:
        ax = Figure(figsize=(7, 7)).add_subplot(1, 1, 1)
    if track.patches:
        mus = np.array([p.mu for p in track.patches])
        coll = PolyCollection([p.polygon for p in track.patches], array=mus, cmap=cmap, alpha=0.55, edgecolors="none")
        coll.set_clim(0.0, max(1.0, float(mus.max())))
        ax.add_collection(coll)
        if colorbar:
            ax.figure.colorbar(coll, ax=ax, label="patch μ", shrink=0.7)
    if track.centerline.shape[0]:
        closed = np.vstack([track.centerline, track.centerline[:1]])
        ax.plot(closed[:, 0], closed[:, 1], "k--", lw=0.8, label="centre line")
        if track.width is not None:
            left, right = _edges(track)
            ax.plot(left[:, 0], left[:, 1], "k-", lw=1.2)
            ax.plot(right[:, 0], right[:, 1], "k-", lw=1.2)
    x0, y0, yaw = track.start_pose
    ax.annotate("", xy=(x0 + 8 * np.cos(yaw), y0 + 8 * np.sin(yaw)), xytext=(x0, y0),
                arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 1.5})
    ax.plot([x0], [y0], "o", color="tab:red", ms=4, label="start")
    ax.autoscale_view()
    if track.kind == "flat" and not track.patches:
        ax.set_xlim(x0 - 50, x0 + 50)
        ax.set_ylim(y0 - 50, y0 + 50)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{track.name}  (default μ = {track.default_mu:g}, length {track.length:.1f} m)")
    return ax
