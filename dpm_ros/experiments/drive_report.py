"""``dpm-ros up --report FILE``: record odometry and commands beside the running graph, then score.

Why a separate recorder: the supervision loop's probe keeps only the newest arrival per topic;
the report needs the whole odometry stream.  It is its own node in its own rclpy context, spun in
a background thread, so it neither slows nor changes the supervision loop.  The numbers come from
:func:`dpm_ros.evaluation.drive_score.score_drive` (odometry alone, no ground truth).
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import yaml


class DriveReportRecorder:
    """Context manager: records ``odom`` and ``steering_cmd`` under the interface's names."""

    def __init__(self, interface: Any = None, namespace: str = "") -> None:
        self.interface = interface
        self.namespace = namespace          # the car's namespace (``up --namespace``): its relative topics
        self.odom: list = []
        self.commands: list = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._mon = None

    def __enter__(self) -> DriveReportRecorder:
        from dpm_ros.graph.monitor import GraphMonitor

        self._mon = GraphMonitor(topics=("odom", "steering_cmd"), name="dpm_ros_report", interface=self.interface,
                                 namespace=self.namespace or "")
        self._thread = threading.Thread(target=self._spin, name="dpm_ros_report", daemon=True)
        self._thread.start()
        return self

    def _spin(self) -> None:
        while not self._stop.is_set():
            self._mon.spin_once(0.05)

    def restart(self) -> None:
        """Drop what was recorded so far (the report counts from now)."""
        for key in ("odom", "steering_cmd"):
            self._mon.records[key].clear()

    def stop(self) -> None:
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.odom = list(self._mon.records["odom"])
        self.commands = list(self._mon.records["steering_cmd"])
        self._mon.close()
        self._thread = None

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def score(self, track) -> dict:
        from dpm_ros.evaluation.drive_score import score_drive

        od = self.odom
        return score_drive(track, [r.t_ns for r in od], [r.x for r in od], [r.y for r in od], [r.vx for r in od],
                           odom_wall=[r.wall for r in od], commands=[(r.t_ns, r.wall) for r in self.commands])


def write_report(path: str | Path, score: dict, meta: dict) -> Path:
    """JSON for ``.json``, else YAML; the run's settings under ``run``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {**score, "run": meta}
    if path.suffix == ".json":
        path.write_text(json.dumps(doc, indent=2) + "\n")
    else:
        path.write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    return path
