"""Publication sequence numbers: what a reader can prove about messages it never saw.

A DDS writer numbers its samples 1, 2, 3, ... (``publication_sequence_number`` in rclpy's
MessageInfo; the recorder stores it as the MCAP record's ``sequence``, "assigned by the publisher"
in the MCAP spec).  A reader of one topic that sees 5, 6, 9 has lost 7 and 8; one whose first
number is 4 started after the writer had published 3.  A number that does not increase starts a
new *run*: another writer incarnation (a respawned node starts at 1 again).  Topics with one writer
at a time (every topic of the dpm_ros contract) are thus counted exactly; the tail (what a writer
published after the reader's last message) needs a second reader that outlived it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass
class SeqRun:
    """One writer incarnation as a reader saw it: first and last number, messages seen."""

    first: int
    last: int
    seen: int = 1

    @property
    def before(self) -> int:
        """Published before the reader's first message of this run (numbers start at 1)."""
        return self.first - 1

    @property
    def missing(self) -> int:
        """Numbers inside [first, last] the reader never got (lost)."""
        return self.last - self.first + 1 - self.seen


class SequenceTracker:
    """The runs of one topic's publication sequence numbers (bounded memory: one record per run)."""

    def __init__(self) -> None:
        self.runs: list[SeqRun] = []

    def add(self, seq: int) -> int:
        """Account one number; returns how many were skipped just before it (0: none lost)."""
        seq = int(seq)
        run = self.runs[-1] if self.runs else None
        if run is None or seq <= run.last:
            self.runs.append(SeqRun(seq, seq))
            return 0
        skipped = seq - run.last - 1
        run.last, run.seen = seq, run.seen + 1
        return skipped

    @property
    def seen(self) -> int:
        return sum(r.seen for r in self.runs)

    @property
    def missing(self) -> int:
        return sum(r.missing for r in self.runs)

    @property
    def before(self) -> int:
        return sum(r.before for r in self.runs)

    @property
    def published(self) -> int:
        """Published by the writers up to the last number seen of each run."""
        return sum(r.last for r in self.runs)

    def to_dict(self) -> dict[str, Any]:
        return {"seen": self.seen, "missing": self.missing, "before": self.before, "published": self.published,
                "runs": [asdict(r) for r in self.runs]}


def track(seqs: list[int]) -> SequenceTracker:
    """A tracker fed with ``seqs`` in reception order."""
    t = SequenceTracker()
    for s in seqs:
        t.add(s)
    return t
