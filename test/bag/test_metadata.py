"""metadata.yaml version 9: shape, no YAML anchors, reading back, bad files, split names."""

from __future__ import annotations

import pytest
import yaml

from dpm_ros.bag import BagError, BagMetadata, FileInfo, TopicInfo, read_metadata, write_metadata
from dpm_ros.bag.metadata import dump_metadata, parse_metadata, serialized_metadata, split_index, storage_file_name
from dpm_ros.bag.qos import QosProfile

QOS = QosProfile(history="unknown", depth=0)


def sample() -> BagMetadata:
    shared = [QOS]  # the same objects in two topics: must not become a YAML anchor
    return BagMetadata(
        topics=[TopicInfo("/vehicle/odom", "nav_msgs/msg/Odometry", shared, "RIHS01_" + "ab" * 32, message_count=3),
                TopicInfo("/vehicle/actuators", "sensor_msgs/msg/JointState", shared, "", message_count=2)],
        files=[FileInfo("run_0.mcap", 100, 50, 4), FileInfo("run_1.mcap", 160, 0, 1)],
        starting_time_ns=100, duration_ns=60, message_count=5)


def test_shape_of_version_9():
    doc = yaml.safe_load(dump_metadata(sample()))
    assert list(doc) == ["rosbag2_bagfile_information"]
    info = doc["rosbag2_bagfile_information"]
    assert list(info) == ["version", "storage_identifier", "duration", "starting_time", "message_count",
                          "topics_with_message_count", "compression_format", "compression_mode",
                          "relative_file_paths", "files", "custom_data", "ros_distro"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    assert info["duration"] == {"nanoseconds": 60}
    assert info["starting_time"] == {"nanoseconds_since_epoch": 100}
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["relative_file_paths"] == ["run_0.mcap", "run_1.mcap"]
    assert info["files"][0] == {"path": "run_0.mcap", "starting_time": {"nanoseconds_since_epoch": 100},
                                "duration": {"nanoseconds": 50}, "message_count": 4}
    tm = info["topics_with_message_count"][0]
    assert tm["message_count"] == 3
    assert list(tm["topic_metadata"]) == ["name", "type", "serialization_format", "offered_qos_profiles",
                                          "type_description_hash"]
    qos = tm["topic_metadata"]["offered_qos_profiles"]
    assert isinstance(qos, list) and qos[0]["history"] == "unknown"  # v9: a YAML list, not a string


def test_no_anchors_and_record_text_has_no_top_key():
    text = dump_metadata(sample())
    assert "&id" not in text and "*id" not in text
    record = serialized_metadata(sample())
    assert "rosbag2_bagfile_information" not in record and "&id" not in record
    assert parse_metadata(record) == sample()


def test_write_and_read_back(tmp_path):
    write_metadata(tmp_path, sample())
    assert read_metadata(tmp_path) == sample()
    assert not list(tmp_path.glob(".*"))  # the temporary file is gone


def test_rosbags_reads_the_metadata(tmp_path):
    """rosbags' own parser accepts the file (it checks the files exist, so create them empty)."""
    from rosbags.rosbag2 import Reader

    write_metadata(tmp_path, sample())
    with pytest.raises(Exception) as err:  # empty files are no MCAP, but the metadata parsed
        Reader(tmp_path).open()
    assert "metadata" not in str(err.value).lower()


@pytest.mark.parametrize("text,match", [
    ("rosbag2_bagfile_information: [1, 2", "is not valid YAML"),
    ("other: 1", "has no rosbag2_bagfile_information map"),
    ("rosbag2_bagfile_information: {version: 12}", "bag version 12 is not supported"),
    ("rosbag2_bagfile_information: {version: 9}", "lacks 'topics_with_message_count'"),
])
def test_bad_metadata_gives_one_line_errors(tmp_path, text, match):
    (tmp_path / "metadata.yaml").write_text(text)
    with pytest.raises(BagError, match=match) as err:
        read_metadata(tmp_path)
    assert "\n" not in str(err.value)


def test_missing_metadata_says_what_to_do(tmp_path):
    with pytest.raises(BagError, match=r"has no metadata.yaml.*dpm-ros bag repair"):
        read_metadata(tmp_path)


def test_split_names(tmp_path):
    bag = tmp_path / "run1"
    assert storage_file_name(bag, 0) == "run1_0.mcap"
    assert storage_file_name(str(bag) + "/", 12) == "run1_12.mcap"
    names = ["run1_10.mcap", "run1_2.mcap", "run1_0.mcap"]
    assert sorted(names, key=split_index) == ["run1_0.mcap", "run1_2.mcap", "run1_10.mcap"]


def test_the_bag_core_imports_no_ros():
    import subprocess
    import sys

    code = ("import sys, dpm_ros.bag, dpm_ros.bag.info, dpm_ros.bag.reader, dpm_ros.bag.writer; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'rcl')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
