"""PNG plots of a drive: trajectory on the track, speed vs v_des, steering, lateral tire forces."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from dpm_ros.experiments.drive_log import DriveLog  # noqa: E402


def _track_backdrop(ax, track, colorbar: bool = True) -> None:
    try:
        from dpm_ros.track.plot import plot_track

        plot_track(track, ax=ax, colorbar=colorbar)
    except Exception:  # noqa: BLE001 - a track without a drawable centre line still gets a plot
        pass


def _save(fig, path: Path, title: str) -> Path:
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_drive(log: DriveLog, track, path: str | Path, title: str = "") -> Path:
    """Write a 2×2 figure for ``log`` on ``track`` to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    ax = axes[0, 0]
    _track_backdrop(ax, track)
    ax.plot(log.column("x"), log.column("y"), "r-", lw=1.2, label="vehicle")
    ax.set_autoscale_on(True)  # the track plot may have fixed limits; the vehicle path decides here
    ax.relim()
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best")
    ax.set_title("trajectory")
    t = log.column("t")
    ax = axes[0, 1]
    ax.plot(t, log.column("v_des"), "k--", label="v_des")
    ax.plot(t, log.column("vx"), "b-", label="vx")
    ax2 = ax.twinx()
    ax2.step(t, log.column("gear"), "g-", where="post", alpha=0.5, label="gear")
    ax2.set_ylabel("gear")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("speed [m/s]")
    ax.legend(loc="upper left")
    ax.set_title("speed tracking (PI)")
    ax = axes[1, 0]
    ax.plot(t, log.column("steer_cmd"), "k--", label="δ command")
    ax.plot(t, log.column("steer"), "m-", label="δ applied")
    ax.plot(t, log.column("throttle_cmd"), "g-", alpha=0.6, label="throttle")
    ax.plot(t, log.column("brake_cmd"), "r-", alpha=0.6, label="brake")
    ax.set_xlabel("t [s]")
    ax.legend(loc="best")
    ax.set_title("commands")
    ax = axes[1, 1]
    ax.plot(t, log.column("fy_front"), label="Fy,f (ground truth)")
    ax.plot(t, log.column("fy_rear"), label="Fy,r (ground truth)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("lateral axle force [N]")
    ax.legend(loc="best")
    ax.set_title("lateral tire forces")
    return _save(fig, path, title)


def plot_closed_loop(result, track, path: str | Path, title: str = "") -> Path:
    """Trajectory on the track (coloured by speed), speed with v_des, ΔCα and steering over time."""
    import numpy as np

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    log = result.log
    fig = plt.figure(figsize=(13, 7))
    ax = fig.add_subplot(1, 2, 1)
    _track_backdrop(ax, track, colorbar=False)
    sc = ax.scatter(log.column("x"), log.column("y"), c=log.column("vx"), s=4, cmap="plasma")
    fig.colorbar(sc, ax=ax, label="vx [m/s]")
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{result.laps_completed} laps, RMSE {result.rmse:.2f} m, mean {result.mean_speed:.2f} m/s"
                 + (" — left the track" if result.left_track else ""))
    t = log.column("t")
    ax = fig.add_subplot(3, 2, 2)
    ax.plot(t, log.column("vx"), label="vx")
    ax.plot(t, log.column("v_des"), "--", label="v_des")
    if "v_ref" in result.extra and len(result.extra["v_ref"]) == len(t):
        ax.plot(t, result.extra["v_ref"], ":", label="v_ref")
    ax.set_ylabel("m/s")
    ax.legend(loc="lower right")
    ax = fig.add_subplot(3, 2, 4)
    d = np.asarray(result.extra.get("delta_c_alpha", []), dtype=float)
    if d.size == len(t) and np.isfinite(d).any():
        ax.plot(t, d / 1000.0, "r-")
    ax.set_ylabel("ΔCα [kN/rad]")
    ax = fig.add_subplot(3, 2, 6)
    ax.plot(t, log.column("steer_cmd"), "k-", label="δ command")
    ax.set_ylabel("δ [rad]")
    ax.set_xlabel("t [s]")
    return _save(fig, path, title)
