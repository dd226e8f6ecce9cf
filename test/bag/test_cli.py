"""``dpm-ros bag info/repair/play`` in-process: the summary, and one-line errors with exit status 2."""

from __future__ import annotations

import os

import pytest
from mcap.reader import make_reader

from dpm_ros.bag import BagWriter
from dpm_ros.cli.main import main

T0 = 1_700_000_000_000_000_000


@pytest.fixture()
def bag(tmp_path, cdr):
    path = tmp_path / "run"
    with BagWriter(path, compression="zstd", chunk_size=1024) as w:
        w.add_topic("/vehicle/odom", "nav_msgs/msg/Odometry")
        w.add_topic("/vehicle/actuators", "sensor_msgs/msg/JointState")
        for i in range(50):
            w.write("/vehicle/odom", cdr.odom(i), T0 + i * 20_000_000)
            w.write("/vehicle/actuators", cdr.joints(i), T0 + i * 20_000_000 + 1)
    return path


def one_line_error(capsys, *parts):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    for p in parts:
        assert p in err, err
    return err


def test_info_lists_topics_types_counts_and_duration(bag, capsys):
    assert main(["bag", "info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "Files:             run_0.mcap" in out
    assert "Duration:          0.980000001s" in out
    assert "Messages:          100" in out
    assert "Topic: /vehicle/odom      | Type: nav_msgs/msg/Odometry      | Count: 50 | Serialization Format: cdr" in out
    assert "Chunk compression: zstd" in out
    assert main(["bag", "info", str(bag / "run_0.mcap")]) == 0  # a single file works too


def test_info_of_a_truncated_bag_shows_what_is_readable_and_fails(bag, capsys):
    mcap = bag / "run_0.mcap"
    with open(mcap, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    os.truncate(mcap, chunks[-3].chunk_start_offset + 30)
    assert main(["bag", "info", str(bag)]) == 2
    captured = capsys.readouterr()
    assert "Messages:" in captured.out  # the intact part is summarized
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "dpm-ros bag info: error: run_0.mcap is damaged: truncated at byte" in err
    assert main(["bag", "repair", str(bag)]) == 0
    assert "run_0.mcap: rewritten with" in capsys.readouterr().out
    assert main(["bag", "info", str(bag)]) == 0


def test_missing_metadata(bag, capsys):
    (bag / "metadata.yaml").unlink()
    assert main(["bag", "info", str(bag)]) == 2
    one_line_error(capsys, "has no metadata.yaml", "dpm-ros bag repair")
    assert main(["bag", "play", str(bag)]) == 2
    one_line_error(capsys, "dpm-ros bag play: error:", "has no metadata.yaml")
    assert main(["bag", "repair", str(bag)]) == 0
    assert "metadata.yaml: 100 messages, 2 topics, 1 files" in capsys.readouterr().out
    assert main(["bag", "info", str(bag)]) == 0


@pytest.mark.parametrize("action", ["info", "play", "repair"])
def test_wrong_path(tmp_path, capsys, action):
    assert main(["bag", action, str(tmp_path / "nope")]) == 2
    one_line_error(capsys, f"dpm-ros bag {action}: error:", "no bag at")


def test_play_refuses_a_truncated_bag_and_unknown_topics(bag, capsys):
    assert main(["bag", "play", str(bag), "--topics", "/nope"]) == 2
    one_line_error(capsys, "topic /nope is not in")
    os.truncate(bag / "run_0.mcap", 2000)
    assert main(["bag", "play", str(bag)]) == 2
    one_line_error(capsys, "run_0.mcap is damaged", "dpm-ros bag repair")


def test_play_of_an_unknown_message_type(tmp_path, capsys):
    path = tmp_path / "fake"
    with BagWriter(path) as w:
        w.add_topic("/x", "fake_msgs/msg/Thing", definition="int32 a\n")
        w.write("/x", b"\x00\x01\x00\x00\x07\x00\x00\x00", 1)
    assert main(["bag", "info", str(path)]) == 0
    capsys.readouterr()
    assert main(["bag", "play", str(path)]) == 2
    one_line_error(capsys, "nothing to play", "message type fake_msgs/msg/Thing is not installed")


def test_not_a_bag(tmp_path, capsys):
    (tmp_path / "x_0.mcap").write_bytes(b"\x89MCAP0\r\n garbage")
    assert main(["bag", "info", str(tmp_path)]) == 2
    one_line_error(capsys, "is not an MCAP file")
    (tmp_path / "notes.txt").write_text("hi")
    assert main(["bag", "info", str(tmp_path / "notes.txt")]) == 2
    one_line_error(capsys, "is not a bag")


@pytest.mark.parametrize("node", ["bag_recorder", "bag_player"])
def test_params_files_hold_valid_declared_parameters(node):
    import importlib

    import yaml

    from dpm_ros.paths import config_file

    specs = {s.name: s for s in importlib.import_module(f"dpm_ros.nodes.{node}").SPECS}
    doc = yaml.safe_load(config_file(f"{node}.yaml").read_text(encoding="utf-8"))
    assert list(doc) == [node]
    params = doc[node]["ros__parameters"]
    assert set(params) - {"use_sim_time"} == set(specs)  # every parameter, documented
    for name, value in params.items():
        if name != "use_sim_time":
            assert specs[name].check(value)[1] is None, name
            assert value == specs[name].default or name == "use_sim_time", name
