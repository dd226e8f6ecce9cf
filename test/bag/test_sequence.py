"""Publication sequence accounting (dpm_ros.bag.sequence) and the writer's publisher-assigned sequence."""

from __future__ import annotations

from mcap.reader import make_reader

from dpm_ros.bag import BagWriter
from dpm_ros.bag.sequence import track


def test_gaps_before_and_runs_are_counted() -> None:
    t = track([3, 4, 5, 8, 9, 1, 2, 4])         # starts at 3; 6, 7 lost; a new writer at 1; 3 lost
    assert [(r.first, r.last, r.seen) for r in t.runs] == [(3, 9, 5), (1, 4, 3)]
    assert t.missing == 3 and t.before == 2 and t.seen == 8
    assert t.published == 9 + 4


def test_add_reports_the_skip_at_once() -> None:
    t = track([1, 2])
    assert t.add(3) == 0
    assert t.add(6) == 2
    assert t.to_dict()["missing"] == 2


def test_a_complete_stream_has_nothing_missing() -> None:
    t = track(list(range(1, 101)))
    assert (t.missing, t.before, t.published, len(t.runs)) == (0, 0, 100, 1)


def test_writer_stores_the_given_sequence(tmp_path) -> None:
    with BagWriter(tmp_path / "b") as bag:
        bag.add_topic("/a", "std_msgs/msg/String")
        for seq in (7, 8, 10):
            bag.write("/a", b"\x00\x01\x00\x00\x01\x00\x00\x00\x00\x00\x00\x00", 1000 + seq, sequence=seq)
        bag.write("/a", b"\x00\x01\x00\x00\x01\x00\x00\x00\x00\x00\x00\x00", 2000)   # no sequence: own count
    files = sorted((tmp_path / "b").glob("*.mcap"))
    with open(files[0], "rb") as f:
        seqs = [m.sequence for _, _, m in make_reader(f).iter_messages()]
    assert seqs == [7, 8, 10, 4]
