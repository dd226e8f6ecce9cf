"""Exact message accounting of a bag against a second reader (dpm_ros.soak.accounting)."""

from __future__ import annotations

from dpm_ros.bag import BagWriter
from dpm_ros.bag.sequence import SeqRun, track
from dpm_ros.soak.accounting import account, account_topic

CDR = b"\x00\x01\x00\x00\x01\x00\x00\x00\x00\x00\x00\x00"   # std_msgs/String ""


def test_complete_bag_with_a_tail_after_the_stop_passes() -> None:
    bag = [SeqRun(1, 10, 10)]
    witness = [SeqRun(1, 12, 12)]
    tail = [(11, 2_000), (12, 2_100)]
    row = account_topic(bag, witness, tail, stopped_ns=1_500)
    assert row == {"published": 12, "in_bag": 10, "gaps": 0, "before": 0, "after_stop": 2, "lost": 0}


def test_tail_published_before_the_stop_is_lost() -> None:
    row = account_topic([SeqRun(1, 10, 10)], [SeqRun(1, 12, 12)], [(11, 1_000), (12, 2_000)], stopped_ns=1_500)
    assert (row["after_stop"], row["lost"]) == (1, 1)


def test_gaps_and_numbers_before_the_first_are_lost() -> None:
    bag = track([3, 4, 6, 7]).runs                  # 1, 2 before the recorder; 5 lost
    row = account_topic(bag, [], [], stopped_ns=0)
    assert (row["published"], row["gaps"], row["before"], row["lost"]) == (7, 1, 2, 3)


def test_a_respawned_writer_is_a_second_run() -> None:
    bag = track([1, 2, 3, 1, 2]).runs
    witness = track([2, 3, 1, 2, 3]).runs            # the witness came late, and saw the new writer's 3rd
    row = account_topic(bag, witness, [(3, 10)], stopped_ns=5)
    assert (row["published"], row["in_bag"], row["after_stop"], row["lost"]) == (6, 5, 1, 0)


def test_account_reads_the_bag_sequences(tmp_path) -> None:
    with BagWriter(tmp_path / "b") as bag:
        bag.add_topic("/a", "std_msgs/msg/String")
        bag.add_topic("/b", "std_msgs/msg/String")
        for seq in (1, 2, 3):
            bag.write("/a", CDR, 100 + seq, 100 + seq, sequence=seq)
        for seq in (1, 3):
            bag.write("/b", CDR, 100 + seq, 100 + seq, sequence=seq)
    witness = {"/a": {"sequence": track([1, 2, 3, 4]).to_dict(), "tail": [(4, 99)]},
               "/b": {"sequence": track([1, 2, 3]).to_dict(), "tail": [(1, 1), (2, 2), (3, 3)]}}
    res = account(tmp_path / "b", witness)
    a, b = res["topics"]["/a"], res["topics"]["/b"]
    assert a["published"] == 4 and a["lost"] == 1 and not a["pass"]     # no recorder stop time: the tail counts
    assert b["gaps"] == 1 and not b["pass"]
    assert res["pass"] is False and res["total"]["in_bag"] == 5
