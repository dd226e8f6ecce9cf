"""rosbag2-compatible MCAP bags without ROS: write, read, inspect and repair.

* :class:`BagWriter` – a bag directory (``metadata.yaml`` v9 + ``<dir>_<n>.mcap``) from CDR bytes.
* :class:`BagReader` – messages in log-time order, decoding from the bag's own schemas, tolerant of
  a recording that was killed.
* :func:`repair` – make such a bag whole again (summary, ``metadata.yaml``).
* :mod:`dpm_ros.bag.schema`, :mod:`dpm_ros.bag.qos`, :mod:`dpm_ros.bag.metadata` – the formats (pure data).

Layers, lowest first: the formats (``errors``, ``qos``, ``schema``, ``metadata``, ``chunk``), the
records scan (``scan``), the unbuffered file (``sink``), then ``reader``, ``writer`` and ``recovery``
(repair); none imports one above it (``test/test_architecture.py``).

The recorder and player nodes (``dpm_ros.nodes.bag_recorder`` / ``bag_player``) are thin shells
around these; ``msg_docs/bags.md`` describes the layout and what reads it.
"""

from __future__ import annotations

from dpm_ros.bag.errors import BagError
from dpm_ros.bag.metadata import BagMetadata, FileInfo, TopicInfo, read_metadata, write_metadata
from dpm_ros.bag.qos import QosProfile
from dpm_ros.bag.reader import BagMessage, BagReader
from dpm_ros.bag.recovery import repair
from dpm_ros.bag.schema import message_definition
from dpm_ros.bag.writer import BagWriter

__all__ = [
    "BagError",
    "BagMessage",
    "BagMetadata",
    "BagReader",
    "BagWriter",
    "FileInfo",
    "QosProfile",
    "TopicInfo",
    "message_definition",
    "read_metadata",
    "repair",
    "write_metadata",
]
