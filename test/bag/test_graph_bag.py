"""bag_recorder and bag_player as processes on a real (isolated) graph.

publish (this process) -> record (bag_recorder) -> replay (bag_player) -> record again: the same
payloads, counts and order per topic; rosbags and mcap_ros2 decode the values that were published;
SIGINT finalizes a bag, SIGKILL leaves one that ``repair`` makes readable.  Every wait is on a
match count, an acknowledgement or a file condition, never a fixed sleep.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from dpm_ros.bag import BagError, BagReader
from dpm_ros.cli.main import main as cli_main
from dpm_ros.graph import NodeGraph, NodeProcess
from dpm_ros.graph.processes import executable_command
from dpm_ros.nodes.topics import STATE_QOS

ODOM, JOINTS, DIAG = "/bagtest/odom", "/bagtest/joints", "/bagtest/status"
TOPICS = [ODOM, JOINTS, DIAG]
N = 120  # messages per topic
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TIMEOUT = 20.0


def odom(i: int) -> Odometry:
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = i, 1000 + i
    m.header.frame_id = "map"
    m.child_frame_id = "base_link"
    m.pose.pose.position.x = 0.5 * i
    m.pose.pose.position.y = -1.0 / (i + 1)
    m.twist.twist.angular.z = 0.01 * i
    m.pose.covariance[7] = float(i)
    return m


def joints(i: int) -> JointState:
    m = JointState(name=["steering", "throttle"], position=[0.001 * i, 0.5], velocity=[float(i)])
    m.header.stamp.sec = i
    return m


def diag(i: int) -> DiagnosticArray:
    m = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name="bagtest", message=f"step {i}",
                                                 values=[KeyValue(key="i", value=str(i))])])
    m.header.stamp.sec = i
    return m


def level(value) -> int:
    """A ``byte`` field: rclpy gives bytes, the decoders give int."""
    return int.from_bytes(value, "little") if isinstance(value, (bytes, bytearray)) else int(value)


class TestPublisher:
    """An rclpy node in this process (own context) that publishes the test messages."""

    __test__ = False

    def __init__(self, name: str) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def spin_until(self, predicate, timeout: float = TIMEOUT) -> bool:
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def wait_matched(self, pubs, count: int = 1) -> None:
        assert self.spin_until(lambda: all(p.get_subscription_count() >= count for p in pubs)), \
            f"subscribers did not match: {[p.get_subscription_count() for p in pubs]}"

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    with NodeGraph(log_dir=tmp_path_factory.mktemp("logs")) as g:
        yield g


def readable(path: Path) -> int:
    """Messages readable in a bag being recorded (0 while there is none yet)."""
    try:
        with BagReader(path) as bag:
            return bag.message_count
    except BagError:
        return 0


def log_ok(proc) -> str:
    text = proc.log()
    assert "Traceback" not in text, text
    return text


@pytest.fixture(scope="module")
def round_trip(graph, tmp_path_factory):
    """Record what this process publishes, replay it (with /clock) and record the replay."""
    root = tmp_path_factory.mktemp("bags")
    first, second = root / "first", root / "second"
    pub = TestPublisher("bagtest_publisher")
    try:
        p_odom = pub.node.create_publisher(Odometry, ODOM, STATE_QOS)
        p_joints = pub.node.create_publisher(JointState, JOINTS, STATE_QOS)
        rec1 = graph.start("bag_recorder", label="rec1", params={
            "output": str(first), "topics": TOPICS, "compression": "zstd", "chunk_size": 8192,
            "discovery_period": 0.1, "flush_period": 0.05})
        pub.wait_matched([p_odom, p_joints])
        t0 = time.monotonic()
        for i in range(N // 2):
            p_odom.publish(odom(i))
            p_joints.publish(joints(i))
            pub.spin_until(lambda: time.monotonic() >= t0 + 0.004 * (i + 1))  # ~250 Hz, as a sim would
        # a topic that appears while recording: picked up by the periodic graph scan
        p_diag = pub.node.create_publisher(DiagnosticArray, DIAG, LATCHED)
        pub.wait_matched([p_diag])
        t0 = time.monotonic()
        for i in range(N // 2, N):
            p_odom.publish(odom(i))
            p_joints.publish(joints(i))
            p_diag.publish(diag(i))
            pub.spin_until(lambda: time.monotonic() >= t0 + 0.004 * (i + 1 - N // 2))
        # every message is in the bag (flushed every 50 ms): then stop
        assert pub.spin_until(lambda: readable(first) >= 2 * N + N // 2), readable(first)
        rc1 = rec1.stop(timeout=TIMEOUT)
    finally:
        pub.close()
    # replay into a second recorder that records everything except the ROS housekeeping topics
    rec2 = graph.start("bag_recorder", label="rec2", params={
        "output": str(second), "exclude": ["/rosout", "/parameter_events"], "discovery_period": 0.1})
    play = graph.start("bag_player", label="play", params={
        "bag": str(first), "wait_for_subscribers": 1, "publish_clock": True, "clock_rate": 100.0})
    rc_play = play.wait(TIMEOUT + 10)
    rc2 = rec2.stop(timeout=TIMEOUT)
    return {"first": first, "second": second, "rc": (rc1, rc_play, rc2), "rec1": rec1, "rec2": rec2, "play": play}


def payloads(path: Path, topics=TOPICS) -> dict[str, list[bytes]]:
    with BagReader(path) as bag:
        assert bag.problems == []
        out: dict[str, list[bytes]] = {t: [] for t in topics}
        for m in bag.messages(topics=[t for t in topics if t in bag.topics()]):
            out[m.topic].append(m.data)
        return out


def test_recording_is_complete_and_counted(round_trip):
    assert round_trip["rc"] == (0, 0, 0), {k: round_trip[k].log() for k in ("rec1", "play", "rec2")}
    log = log_ok(round_trip["rec1"])
    for topic, n in ((ODOM, N), (JOINTS, N), (DIAG, N // 2)):
        assert f"{topic}: received {n}, written {n}" in log, log
    assert "every received message was written" in log
    assert f"subscribed to {DIAG} (diagnostic_msgs/msg/DiagnosticArray, reliable, transient_local" in log
    log_ok(round_trip["play"])
    with BagReader(round_trip["first"]) as bag:
        topics = bag.topics()
        assert {t: topics[t].message_count for t in TOPICS} == {ODOM: N, JOINTS: N, DIAG: N // 2}
        assert topics[ODOM].type_description_hash.startswith("RIHS01_")
        assert topics[DIAG].offered_qos_profiles[0].durability == "transient_local"
        assert bag.metadata.message_count == 2 * N + N // 2
        msgs = list(bag.messages(topics=[ODOM]))
        assert all(m.publish_time_ns <= m.log_time_ns for m in msgs)  # source stamp, then reception


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_independent_readers_decode_the_published_values(round_trip, typestore):
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    def check(topic: str, values: list) -> None:
        if topic == ODOM:
            expect = [(m.header.stamp.sec, m.header.stamp.nanosec, m.child_frame_id, m.pose.pose.position.x,
                       m.pose.pose.position.y, m.twist.twist.angular.z, m.pose.covariance[7])
                      for m in map(odom, range(N))]
            got = [(m.header.stamp.sec, m.header.stamp.nanosec, m.child_frame_id, m.pose.pose.position.x,
                    m.pose.pose.position.y, m.twist.twist.angular.z, m.pose.covariance[7]) for m in values]
        elif topic == JOINTS:
            expect = [(list(m.name), list(m.position), list(m.velocity)) for m in map(joints, range(N))]
            got = [(list(m.name), [float(v) for v in m.position], [float(v) for v in m.velocity]) for m in values]
        else:
            expect = [(level(m.status[0].level), m.status[0].message, m.status[0].values[0].value)
                      for m in map(diag, range(N // 2, N))]
            got = [(level(m.status[0].level), m.status[0].message, m.status[0].values[0].value) for m in values]
        assert got == expect, topic

    first = round_trip["first"]
    with Reader(first) as reader:  # typestore of ROS 2 Jazzy
        got: dict[str, list] = {t: [] for t in TOPICS}
        for conn, _, raw in reader.messages():
            got[conn.topic].append(typestore.deserialize_cdr(raw, conn.msgtype))
    for topic, values in got.items():
        check(topic, values)
    with AnyReader([first]) as reader:  # types (and type hashes, which it checks) from the bag
        got = {t: [] for t in TOPICS}
        for conn, _, raw in reader.messages():
            got[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    for topic, values in got.items():
        check(topic, values)
    got = {t: [] for t in TOPICS}
    for path in sorted(first.glob("*.mcap")):
        for m in read_ros2_messages(str(path)):
            got[m.channel.topic].append(m.ros_msg)
    for topic, values in got.items():
        check(topic, values)


def test_replay_recorded_again_is_identical(round_trip):
    first, second = payloads(round_trip["first"]), payloads(round_trip["second"])
    assert {t: len(v) for t, v in second.items()} == {t: len(v) for t, v in first.items()}
    assert second == first  # payloads, counts and order per topic
    log = log_ok(round_trip["rec2"])
    assert "every received message was written" in log
    with BagReader(round_trip["first"]) as a, BagReader(round_trip["second"]) as b:
        ta, tb = a.topics(), b.topics()
        for t in TOPICS:  # the player offered what the original publishers offered
            qa, qb = ta[t].offered_qos_profiles[0], tb[t].offered_qos_profiles[0]
            assert (qa.reliability, qa.durability) == (qb.reliability, qb.durability), t
        span_a = [m.log_time_ns for m in a.messages(topics=[ODOM])]
        span_b = [m.log_time_ns for m in b.messages(topics=[ODOM])]
        da, db = (span_a[-1] - span_a[0]) * 1e-9, (span_b[-1] - span_b[0]) * 1e-9
        assert abs(db - da) < 0.2 * da + 0.05, (da, db)  # the original timing, rate 1


def test_player_publishes_clock_from_the_bag_time(round_trip):
    with BagReader(round_trip["first"]) as a:
        start, end = a.readable.starting_time_ns, a.readable.end_time_ns
    with BagReader(round_trip["second"]) as b:
        assert "/clock" in b.topics()
        clocks = [b.decode(m).clock for m in b.messages(topics=["/clock"])]
    ns = [c.sec * 1_000_000_000 + c.nanosec for c in clocks]
    assert len(ns) > 5 and ns == sorted(ns)
    assert start <= ns[0] and ns[-1] <= end


def test_sigint_finalizes_and_sigkill_leaves_a_repairable_bag(graph, tmp_path, typestore, capsys):
    topic = "/bagtest/signals"
    cli_bag, killed = tmp_path / "cli", tmp_path / "killed"
    pub = TestPublisher("bagtest_signals")
    try:
        p = pub.node.create_publisher(Odometry, topic, STATE_QOS)
        # `dpm-ros bag record` (the node in the CLI process) gets SIGINT, the bag_recorder node SIGKILL
        argv = [sys.executable, "-m", "dpm_ros.cli.main", "bag", "record", topic, "-o", str(cli_bag),
                "--compression", "lz4", "--discovery-period", "0.1", "--ros-args", "-p", "flush_period:=0.05"]
        cli = NodeProcess("cli_record", argv, graph.log_dir / "cli_record.log", graph.env)
        graph.processes.append(cli)
        node = graph.start("bag_recorder", label="killed", params={
            "output": str(killed), "topics": [topic], "chunk_size": 4096, "flush_period": 0.1,
            "discovery_period": 0.1})
        pub.wait_matched([p], count=2)
        for i in range(200):
            p.publish(odom(i))
        assert pub.spin_until(lambda: readable(cli_bag) >= 200 and readable(killed) >= 200)
        cli.send_signal(signal.SIGINT)  # while messages keep coming
        for i in range(200, 400):
            p.publish(odom(i))
            pub.executor.spin_once(timeout_sec=0.001)
        assert cli.wait(TIMEOUT) == 0, cli.log()
        # flushed chunks reach the disk as they complete: all 400 are there before the SIGKILL
        assert pub.spin_until(lambda: readable(killed) >= 400), readable(killed)
        node.kill()
    finally:
        pub.close()
    log = log_ok(cli)
    assert "every received message was written" in log, log
    with BagReader(cli_bag) as bag:
        assert bag.problems == []
        xs = [bag.decode(m).pose.pose.position.x for m in bag.messages()]
    assert len(xs) >= 200 and xs == [0.5 * i for i in range(len(xs))]  # an unbroken prefix
    assert not (killed / "metadata.yaml").exists()
    assert cli_main(["bag", "info", str(killed)]) == 2
    err = capsys.readouterr().err
    assert "has no metadata.yaml" in err and "Traceback" not in err
    assert cli_main(["bag", "repair", str(killed)]) == 0
    from rosbags.rosbag2 import Reader

    with Reader(killed) as reader:
        xs = [typestore.deserialize_cdr(raw, c.msgtype).pose.pose.position.x for c, _, raw in reader.messages()]
    assert xs == [0.5 * i for i in range(400)]


def test_nodes_refuse_bad_input_with_one_line(graph, tmp_path):
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "x").write_text("")
    rec = graph.start("bag_recorder", label="busy", params={"output": str(busy)})
    play = graph.start("bag_player", label="nobag", params={"bag": str(tmp_path / "missing")})
    helps = [subprocess.Popen([*executable_command(n), "--help"], stdout=subprocess.PIPE, text=True)
             for n in ("bag_recorder", "bag_player")]
    assert rec.wait(TIMEOUT) == 2 and play.wait(TIMEOUT) == 2
    for proc, text in ((rec, "cannot start: cannot record to"), (play, "cannot start: no bag at")):
        log = log_ok(proc)
        lines = [line for line in log.splitlines() if line.strip()]
        assert len(lines) == 1 and text in lines[0], log
    for h, n in zip(helps, ("bag_recorder", "bag_player")):
        out, _ = h.communicate(timeout=TIMEOUT)
        assert h.returncode == 0 and out.startswith(f"usage: {n}")


def test_player_without_a_bag_idles_until_the_parameter_is_set(graph, round_trip, tmp_path):
    """No bag: the node waits (it still stops cleanly on SIGINT); a bad bag set at run time is
    refused with the reason; a good one is played, after which the node exits 0."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    idle = graph.start("bag_player", label="idle", name="bag_player_idle")
    waiting = graph.start("bag_player", label="waiting", name="bag_player_set", params={"ack_timeout": 0.0})
    pub = TestPublisher("bagtest_param_client")
    try:
        client = AsyncParameterClient(pub.node, "/bag_player_set")
        assert client.wait_for_services(timeout_sec=TIMEOUT)

        def set_bag(value: str):
            future = client.set_parameters([Parameter("bag", value=value)])
            assert pub.spin_until(future.done)
            return future.result().results[0]

        refused = set_bag(str(tmp_path / "missing"))
        assert not refused.successful and "no bag at" in refused.reason
        assert set_bag(str(round_trip["first"])).successful
        assert waiting.wait(TIMEOUT) == 0, waiting.log()
        assert idle.running()
        assert idle.stop(timeout=TIMEOUT) == 0
    finally:
        pub.close()
    assert f"played {2 * N + N // 2} messages; done" in log_ok(waiting)
    assert "no bag given: waiting for one" in log_ok(idle)


def test_player_rate_offset_filter_remap_and_loop(graph, round_trip, tmp_path):
    """Rate 4, from +0.25 s, only the odometry, renamed, twice round: what a recorder sees."""
    with BagReader(round_trip["first"]) as bag:
        start = bag.readable.starting_time_ns
        msgs = list(bag.messages(topics=[ODOM], start_ns=start + 250_000_000))
    one_pass = [m.data for m in msgs]
    span = (msgs[-1].log_time_ns - msgs[0].log_time_ns) * 1e-9
    out = tmp_path / "replayed"
    rec = graph.start("bag_recorder", label="rec_loop", params={
        "output": str(out), "topics": ["/bagtest/replayed"], "discovery_period": 0.1, "flush_period": 0.05})
    play = graph.start("bag_player", label="play_loop", params={
        "bag": str(round_trip["first"]), "rate": 4.0, "start_offset": 0.25, "loop": True, "topics": [ODOM],
        "remap": [f"{ODOM}:=/bagtest/replayed"], "wait_for_subscribers": 1})
    pub = TestPublisher("bagtest_loop_watch")
    try:
        assert pub.spin_until(lambda: readable(out) >= 2 * len(one_pass)), readable(out)
        assert play.running()  # loop: it does not end by itself
        assert play.stop(timeout=TIMEOUT) == 0
        assert rec.stop(timeout=TIMEOUT) == 0
    finally:
        pub.close()
    log_ok(play)
    with BagReader(out) as bag:
        assert list(bag.topics()) == ["/bagtest/replayed"]
        got = list(bag.messages())
    data = [m.data for m in got]
    assert data[:2 * len(one_pass)] == one_pass + one_pass  # whole passes, in order
    first_pass = got[:len(one_pass)]
    replay_span = (first_pass[-1].log_time_ns - first_pass[0].log_time_ns) * 1e-9
    assert abs(replay_span - span / 4) < 0.1 * span + 0.03, (span, replay_span)
