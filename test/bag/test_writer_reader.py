"""BagWriter/BagReader without ROS: layout, compression, splits, independent readers, damage."""

from __future__ import annotations

import os

import pytest
import yaml
from mcap.reader import make_reader

from dpm_ros.bag import BagError, BagReader, BagWriter, repair
from dpm_ros.bag.qos import QosProfile, parse_profiles

TOPICS = {"/vehicle/odom": "nav_msgs/msg/Odometry", "/vehicle/actuators": "sensor_msgs/msg/JointState",
          "/ground_truth/vehicle_status": "diagnostic_msgs/msg/DiagnosticArray"}
QOS = [QosProfile(history="unknown", depth=0)]
HASH = "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"  # nav_msgs/msg/Odometry
T0 = 1_700_000_000_000_000_000


def write_bag(path, cdr, n=60, **kw):
    """n steps, 10 ms apart; each step one message per topic.  Returns {topic: [payload, ...]}."""
    made = {t: [] for t in TOPICS}
    with BagWriter(path, **kw) as bag:
        for topic, typ in TOPICS.items():
            bag.add_topic(topic, typ, QOS, HASH if topic == "/vehicle/odom" else "")
        for i in range(n):
            t = T0 + i * 10_000_000
            for k, (topic, make) in enumerate(zip(TOPICS, (cdr.odom, cdr.joints, cdr.diag))):
                data = make(i)
                bag.write(topic, data, t + k, t - 1000)
                made[topic].append(data)
    return made


def by_topic(messages):
    out = {}
    for m in messages:
        out.setdefault(m.topic, []).append(m.data)
    return out


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_round_trip_and_mcap_records(tmp_path, cdr, compression):
    bag_dir = tmp_path / "run"
    made = write_bag(bag_dir, cdr, compression=compression, chunk_size=4096)
    assert sorted(os.listdir(bag_dir)) == ["metadata.yaml", "run_0.mcap"]
    with BagReader(bag_dir) as bag:
        assert bag.problems == []
        msgs = list(bag.messages())
        assert by_topic(msgs) == made
        assert [m.log_time_ns for m in msgs] == sorted(m.log_time_ns for m in msgs)
        assert msgs[0].publish_time_ns == T0 - 1000 and msgs[0].type == "nav_msgs/msg/Odometry"
        odom = bag.decode(msgs[0])
        assert odom.pose.pose.position.x == 0.0 and odom.child_frame_id == "base_link"
    with open(bag_dir / "run_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {s.name for s in summary.schemas.values()} == set(TOPICS.values())
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(TOPICS)
        odom = channels["/vehicle/odom"]
        assert odom.message_encoding == "cdr"
        assert set(odom.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert odom.metadata["topic_type_hash"] == HASH
        # not given: taken from the installed type description (what rosbags' AnyReader checks)
        assert channels["/vehicle/actuators"].metadata["topic_type_hash"] == \
            "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
        assert parse_profiles(odom.metadata["offered_qos_profiles"]) == QOS
        chunks = summary.chunk_indexes
        assert len(chunks) > 3 and {c.compression for c in chunks} == {"" if compression == "none" else compression}
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(records) == 2  # at open and at close
        last = yaml.safe_load(records[-1].metadata["serialized_metadata"])
        assert last["message_count"] == 3 * 60 and last["version"] == 9


def test_rosbags_decodes_every_message(tmp_path, cdr, typestore):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    bag_dir = tmp_path / "run"
    made = write_bag(bag_dir, cdr, compression="zstd", chunk_size=2048)
    with Reader(bag_dir) as reader:  # the Jazzy typestore
        assert reader.message_count == 180
        got = {}
        for conn, _, raw in reader.messages():
            got.setdefault(conn.topic, []).append(typestore.deserialize_cdr(raw, conn.msgtype))
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        odom = next(c for c in reader.connections if c.topic == "/vehicle/odom")
        assert odom.ext.offered_qos_profiles[0].depth == 0
    assert [m.pose.pose.position.x for m in got["/vehicle/odom"]] == [float(i) for i in range(60)]
    assert [m.status[0].values[0].value for m in got["/ground_truth/vehicle_status"]] == [str(i) for i in range(60)]
    with AnyReader([bag_dir]) as reader:  # types from the bag's own schemas
        n = 0
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            n += 1
        assert n == 180 and msg.header.stamp.sec == 59
    assert sum(len(v) for v in made.values()) == 180


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_mcap_ros2_decodes_every_message(tmp_path, cdr):
    from mcap_ros2.reader import read_ros2_messages

    bag_dir = tmp_path / "run"
    write_bag(bag_dir, cdr, compression="lz4")
    got = {}
    for m in read_ros2_messages(str(bag_dir / "run_0.mcap")):
        got.setdefault(m.channel.topic, []).append(m.ros_msg)
    assert [j.position[0] for j in got["/vehicle/actuators"]] == pytest.approx([0.01 * i for i in range(60)])
    assert [s.header.stamp.sec for s in got["/ground_truth/vehicle_status"]] == list(range(60))


def test_split_by_size_and_duration(tmp_path, cdr):
    made = write_bag(tmp_path / "big", cdr, n=120, chunk_size=2048, max_bag_size=6000)
    names = sorted(os.listdir(tmp_path / "big"), key=lambda n: (len(n), n))
    assert names[-1] == "metadata.yaml" and len(names) > 3
    assert names[:-1] == [f"big_{i}.mcap" for i in range(len(names) - 1)]
    with BagReader(tmp_path / "big") as bag:
        meta = bag.metadata
        assert meta.relative_file_paths == names[:-1]
        assert sum(f.message_count for f in meta.files) == meta.message_count == 360
        assert by_topic(bag.messages()) == made  # order kept across files
    from rosbags.rosbag2 import Reader

    with Reader(tmp_path / "big") as reader:
        assert sum(1 for _ in reader.messages()) == 360
    write_bag(tmp_path / "dur", cdr, n=100, max_bag_duration_ns=250_000_000)  # 1 s in 0.25 s files
    with BagReader(tmp_path / "dur") as bag:
        files = bag.metadata.files
        assert len(files) == 4 and all(f.duration_ns < 250_000_000 for f in files)


def test_log_time_order_across_chunks_and_filters(tmp_path, cdr):
    with BagWriter(tmp_path / "b", chunk_size=200) as bag:
        bag.add_topic("/a", "sensor_msgs/msg/JointState")
        bag.add_topic("/b", "sensor_msgs/msg/JointState")
        for i in range(40):  # /b is written late: its times interleave with earlier chunks of /a
            bag.write("/a", cdr.joints(i), 1000 + 10 * i)
        for i in range(40):
            bag.write("/b", cdr.joints(i), 1005 + 10 * i)
    with BagReader(tmp_path / "b") as bag:
        times = [m.log_time_ns for m in bag.messages()]
        assert times == sorted(times) and len(times) == 80
        assert [m.topic for m in bag.messages()][:4] == ["/a", "/b", "/a", "/b"]
        window = list(bag.messages(topics=["/b"], start_ns=1100, stop_ns=1200))
        assert [m.log_time_ns for m in window] == [1105 + 10 * k for k in range(10)]
        with pytest.raises(BagError, match="topic /c is not in"):
            list(bag.messages(topics=["/c"]))


def test_refuses_a_non_empty_directory(tmp_path):
    (tmp_path / "x").write_text("")
    with pytest.raises(BagError, match="exists and is not empty"):
        BagWriter(tmp_path).open()


def test_unknown_type_needs_a_definition(tmp_path, cdr):
    with BagWriter(tmp_path / "u") as bag, pytest.raises(BagError, match="no message definition for fake_msgs"):
        bag.add_topic("/x", "fake_msgs/msg/Thing")
    with BagWriter(tmp_path / "v") as bag:  # with its definition the bag stays readable anywhere
        bag.add_topic("/x", "fake_msgs/msg/Thing", definition="int32 a\nstring b\n")
        bag.write("/x", b"\x00\x01\x00\x00" + (7).to_bytes(4, "little") + (3).to_bytes(4, "little") + b"hi\x00", 5)
    with BagReader(tmp_path / "v") as bag:
        (msg,) = bag.messages()
        decoded = bag.decode(msg)
        assert (decoded.a, decoded.b) == (7, "hi")
        with pytest.raises(BagError, match="cannot decode a message of /x") as err:
            bag.decode("/x", b"\x00\x01\x00\x00\x01")
        assert "\n" not in str(err.value)


@pytest.mark.parametrize("case", ["wrong_path", "empty_dir", "not_mcap", "metadata_lists_missing_file"])
def test_unreadable_bags_give_one_line_errors(tmp_path, cdr, case):
    path = tmp_path / "bag"
    if case == "empty_dir":
        path.mkdir()
        match = "is not a bag: no metadata.yaml and no .mcap files"
    elif case == "not_mcap":
        path.mkdir()
        (path / "bag_0.mcap").write_bytes(b"this is no mcap file")
        match = "is not an MCAP file"
    elif case == "metadata_lists_missing_file":
        write_bag(path, cdr, n=2)
        (path / "bag_0.mcap").unlink()
        match = "none of the files listed in metadata.yaml exists"
    else:
        match = "no bag at .*: no such file or directory"
    with pytest.raises(BagError, match=match) as err:
        BagReader(path).open()
    assert "\n" not in str(err.value)


def test_truncated_file_reads_up_to_the_last_complete_chunk_and_repairs(tmp_path, cdr, typestore):
    bag_dir = tmp_path / "cut"
    made = write_bag(bag_dir, cdr, compression="zstd", chunk_size=2048)
    mcap = bag_dir / "cut_0.mcap"
    with open(mcap, "rb") as f:  # cut inside a chunk in the middle of the data
        chunks = make_reader(f).get_summary().chunk_indexes
    middle = chunks[len(chunks) // 2]
    os.truncate(mcap, middle.chunk_start_offset + middle.chunk_length // 2)
    with BagReader(bag_dir) as bag:
        (problem,) = bag.problems
        assert "cut_0.mcap is damaged: truncated at byte" in problem and "dpm-ros bag repair" in problem
        got = by_topic(bag.messages())
        n = len(got["/vehicle/odom"])
        assert 10 < n < 60
        for topic, payloads in got.items():  # an intact prefix of what was written
            assert payloads == made[topic][:len(payloads)]
    report = repair(bag_dir)
    assert "dropped truncated" in report.lines()[0]
    from rosbags.rosbag2 import Reader

    with Reader(bag_dir) as reader:
        xs = [typestore.deserialize_cdr(raw, c.msgtype).pose.pose.position.x
              for c, _, raw in reader.messages() if c.topic == "/vehicle/odom"]
    assert xs == [float(i) for i in range(n)]
    with BagReader(bag_dir) as bag:
        assert bag.problems == [] and by_topic(bag.messages()) == got


def test_missing_metadata_is_read_from_the_files_and_repaired(tmp_path, cdr):
    bag_dir = tmp_path / "nometa"
    made = write_bag(bag_dir, cdr, n=20, max_bag_size=3000, chunk_size=1024)
    (bag_dir / "metadata.yaml").unlink()
    with BagReader(bag_dir) as bag:
        (problem,) = bag.problems
        assert "has no metadata.yaml" in problem and "dpm-ros bag repair" in problem
        assert by_topic(bag.messages()) == made
        assert bag.topics()["/vehicle/odom"].type_description_hash == HASH
    report = repair(bag_dir)
    assert report.rewritten == []  # the files themselves were complete
    with BagReader(bag_dir) as bag:
        assert bag.problems == [] and bag.metadata.message_count == 60
        assert bag.metadata.topic("/vehicle/odom").offered_qos_profiles == QOS


def test_single_mcap_file_and_closed_reader(tmp_path, cdr):
    write_bag(tmp_path / "one", cdr, n=3)
    reader = BagReader(tmp_path / "one" / "one_0.mcap")
    with reader as bag:
        assert bag.message_count == 9 and bag.problems == []
    with pytest.raises(BagError, match="is not open"):
        reader.topics()
