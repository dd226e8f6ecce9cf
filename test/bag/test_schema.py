"""ros2msg schema text: the root .msg verbatim, then each dependency once, depth-first, sorted."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from dpm_ros.bag import BagError
from dpm_ros.bag.schema import (
    DELIMITER,
    definition_blocks,
    dependencies,
    find_msg_file,
    full_type_name,
    message_definition,
    split_type,
)

SHARE = Path(sys.prefix) / "share"


def msg_text(pkg: str, name: str) -> str:
    return (SHARE / pkg / "msg" / f"{name}.msg").read_text()


def test_odometry_has_every_dependency_once_in_rosbag2_order():
    text = message_definition("nav_msgs/msg/Odometry")
    heads = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    # depth-first; the dependencies of each file in sorted order (what rosbag2 writes)
    assert heads == [
        "geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose", "geometry_msgs/Point",
        "geometry_msgs/Quaternion", "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist",
        "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time",
    ]
    assert text.startswith(msg_text("nav_msgs", "Odometry"))
    assert text.count(DELIMITER) == len(heads)
    assert f"\n{DELIMITER}\nMSG: geometry_msgs/PoseWithCovariance\n" in text


def test_blocks_are_the_installed_files_verbatim():
    blocks = definition_blocks(message_definition("diagnostic_msgs/msg/DiagnosticArray"))
    assert blocks[""] == msg_text("diagnostic_msgs", "DiagnosticArray")
    for name in ("diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue", "std_msgs/Header",
                 "builtin_interfaces/Time"):
        pkg, typ = name.split("/")
        assert blocks[name] == msg_text(pkg, typ)


def test_dependency_parsing_handles_comments_arrays_bounds_constants_and_bare_names():
    text = (
        "# a comment mentioning geometry_msgs/Point\n"
        "uint8 OK=0  # constant\n"
        "std_msgs/Header header\n"
        "Pose[] poses         # bare name: same package\n"
        "geometry_msgs/Vector3[3] fixed\n"
        "string<=10 short_name\n"
        "float64[<=4] bounded\n"
        "  wstring w\n"
    )
    assert dependencies(text, "geometry_msgs") == ["geometry_msgs/Pose", "geometry_msgs/Vector3", "std_msgs/Header"]


def test_loader_and_bare_names_resolve_in_the_referencing_package():
    files = {("pkg_a", "Outer"): "Inner a\npkg_b/Leaf b\n", ("pkg_a", "Inner"): "pkg_b/Leaf leaf\nint32 x\n",
             ("pkg_b", "Leaf"): "float64 v\n"}
    def loader(pkg: str, name: str) -> str:
        if (pkg, name) not in files:
            raise BagError(f"no {pkg}/{name}")
        return files[(pkg, name)]

    text = message_definition("pkg_a/msg/Outer", loader=loader)
    blocks = definition_blocks(text)
    assert list(blocks) == ["", "pkg_a/Inner", "pkg_b/Leaf"]  # Leaf once, below Inner (depth first)
    assert blocks["pkg_b/Leaf"] == "float64 v\n"


def test_mcap_ros2_and_rosbags_parse_the_text():
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.typesys import get_types_from_msg

    for t in ("nav_msgs/msg/Odometry", "sensor_msgs/msg/JointState", "diagnostic_msgs/msg/DiagnosticArray"):
        text = message_definition(t)
        schema = Schema(id=1, name=t, encoding="ros2msg", data=text.encode())
        assert DecoderFactory().decoder_for("cdr", schema) is not None
        assert t in get_types_from_msg(text, t)


@pytest.mark.parametrize("name,match", [
    ("no_such_pkg/msg/Thing", "no message definition for no_such_pkg/msg/Thing"),
    ("nav_msgs/msg/NoSuchType", "NoSuchType.msg not found"),
    ("not a type", "is not of the form pkg/msg/Type"),
    ("pkg/action/Fibonacci_Feedback", "is not of the form"),
])
def test_unknown_types_give_one_line_errors(name, match):
    with pytest.raises(BagError, match=match) as err:
        message_definition(name)
    assert "\n" not in str(err.value)


def test_type_names():
    assert split_type("geometry_msgs/Pose") == ("geometry_msgs", "Pose")
    assert full_type_name("geometry_msgs/Pose") == "geometry_msgs/msg/Pose"
    assert find_msg_file("std_msgs/msg/Header", [sys.prefix]) == SHARE / "std_msgs" / "msg" / "Header.msg"
