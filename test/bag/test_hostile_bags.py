"""Issue [F] part 5: hostile bags end in one line and exit status 2 within seconds, through the real
``dpm-ros`` (``bag info``/``bag play``/``bag repair``/``train``) under a memory cap, and the
limits they hit leave every real bag alone."""

from __future__ import annotations

import os
import struct
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import hostile  # noqa: E402  (test/hostile.py)

from dpm_ros.bag import BagError, BagReader, BagWriter, repair  # noqa: E402
from dpm_ros.bag.chunk import ChunkDamage, allowed_uncompressed, records_of  # noqa: E402
from dpm_ros.limits import MAX_CHUNK_UNCOMPRESSED, MAX_COMPRESSION_RATIO  # noqa: E402

MCAP = "000_zigzag_mu0.60_0.mcap"


def _train(data: Path, cache: Path, out: Path) -> list[str]:
    return ["train", "--model", "ffnn", "--data", str(data), "--out", str(out / "m.pt"), "--epochs", "1",
            "--cache-dir", str(cache)]


@pytest.fixture(scope="module")
def bomb(tmp_path_factory):
    return hostile.chunk_bomb_bag(tmp_path_factory.mktemp("bomb") / "bag")


# ---- chunks that declare more than they hold -----------------------------------------------------
@pytest.mark.parametrize("action", ["info", "play"])
def test_chunk_bomb_is_refused_by_bag_info_and_play(bomb, action):
    assert bomb.joinpath(MCAP).stat().st_size < 40_000  # the "16 kB bag"
    out = hostile.run_cli("bag", action, str(bomb))
    hostile.assert_one_line_error(out, f"bag {action}", MCAP, "declares 8589934592 bytes uncompressed")


def test_chunk_bomb_is_refused_by_train(bomb, tmp_path):
    out = hostile.run_cli(*_train(bomb, tmp_path / "cache", tmp_path))
    hostile.assert_one_line_error(out, "train", MCAP, "declares 8589934592 bytes uncompressed")


def test_huge_declared_size_is_refused_by_train_and_info(tmp_path):
    bag = hostile.declared_size_bag(tmp_path / "bag")          # a zstd chunk declaring 2**62 bytes
    out = hostile.run_cli(*_train(bag, tmp_path / "cache", tmp_path))
    hostile.assert_one_line_error(out, "train", "bag_0.mcap", f"declares {1 << 62} bytes")
    # the summary is intact, yet info looks at each chunk's head (a few bytes) and says so
    out = hostile.run_cli("bag", "info", str(bag))
    hostile.assert_one_line_error(out, "bag info", "bag_0.mcap", f"declares {1 << 62}")


def test_a_chunk_record_longer_than_the_file_is_refused_by_train(tmp_path):
    bag = hostile.long_record_bag(tmp_path / "bag")            # f.read(2**62) was a MemoryError
    out = hostile.run_cli(*_train(bag, tmp_path / "cache", tmp_path))
    hostile.assert_one_line_error(out, "train", MCAP, "declares more bytes than the file holds")


def test_a_bomb_within_the_size_cap_is_refused_by_its_ratio(tmp_path):
    # declares what it holds, under MAX_CHUNK_UNCOMPRESSED, but at ~30 000 : 1: the old reader
    # inflated it and walked 55 million empty records (minutes)
    declared = 500 << 20
    bag = hostile.chunk_bomb_bag(tmp_path / "bag", declared=declared, inflated_mib=500)
    out = hostile.run_cli("bag", "info", str(bag))
    hostile.assert_one_line_error(out, "bag info", MCAP, f"declares {declared} bytes", "decompression bomb")


def test_zero_length_record_flood_stops_at_once():
    # what a bomb inflates to, if it declared its size honestly: 9-byte empty records, or opcode 0
    with pytest.raises(ChunkDamage, match="reserved opcode 0"):
        records_of(bytes(64 << 20))
    t0 = time.monotonic()
    with pytest.raises(ChunkDamage, match="empty records"):
        records_of(struct.pack("<BQ", 0x80, 0) * (8 << 20))
    assert time.monotonic() - t0 < 2


def test_a_zero_filled_tail_ends_the_scan_with_the_reason(tmp_path):
    bag, mcap = hostile.copy_bag(tmp_path / "bag")
    data = mcap.read_bytes()
    off = hostile.chunks(data)[-1][0]
    mcap.write_bytes(data[:off])
    with open(mcap, "r+b") as f:            # a power cut: the file's tail is allocated but zero (sparse here)
        f.truncate(off + (256 << 20))
    t0 = time.monotonic()
    with BagReader(bag) as reader:
        problems = reader.problems
    assert time.monotonic() - t0 < 5
    assert any("reserved opcode 0 at byte" in p for p in problems), problems


# ---- files that are not what they seem ---------------------------------------------------------------
def test_yaml_billion_laughs_in_metadata_is_refused(tmp_path):
    bag = hostile.yaml_alias_bag(tmp_path / "bag")
    out = hostile.run_cli("bag", "info", str(bag))
    hostile.assert_one_line_error(out, "bag info", "metadata.yaml", "aliases are not allowed")
    out = hostile.run_cli(*_train(bag, tmp_path / "cache", tmp_path))
    hostile.assert_one_line_error(out, "train", "metadata.yaml", "aliases are not allowed")


@pytest.mark.parametrize("make, reason", [(hostile.fifo_bag, "is a FIFO"),
                                          (hostile.urandom_link_bag, "symlink out of")])
def test_fifo_and_device_link_are_refused_by_train_with_a_cache(tmp_path, make, reason):
    bag = make(tmp_path / "bag")
    out = hostile.run_cli(*_train(bag, tmp_path / "cache", tmp_path))
    hostile.assert_one_line_error(out, "train", MCAP, reason)
    hostile.assert_one_line_error(hostile.run_cli("bag", "info", str(bag)), "bag info", MCAP, reason)


def test_a_device_inside_the_bag_folder_is_refused(tmp_path):
    bag, mcap = hostile.copy_bag(tmp_path / "bag")
    mcap.unlink()
    (bag / "dev").symlink_to("/dev", target_is_directory=True)
    mcap.symlink_to(Path("dev") / "zero")   # resolves outside too; a link that stays inside is fine:
    with pytest.raises(BagError, match="symlink out of"):
        BagReader(bag).open()
    mcap.unlink()
    (bag / "real.bin").write_bytes(hostile.SAMPLE_BAG.joinpath(MCAP).read_bytes())
    mcap.symlink_to("real.bin")
    with BagReader(bag) as reader:
        assert reader.message_count == 2662 and not reader.problems


# ---- repair keeps what reads, and says what it dropped -----------------------------------------------
def test_repair_of_a_corrupt_chunk_leaves_a_bag_that_reads(tmp_path):
    bag = hostile.corrupt_chunk_bag(tmp_path / "bag")
    out = hostile.run_cli("bag", "repair", str(bag))
    assert out.returncode == 0, out.stderr
    assert "dropped damaged chunk (cannot decompress" in out.stdout
    with BagReader(bag) as reader:           # everything it reports now reads, CRCs included
        assert not reader.problems
        assert sum(1 for _ in reader.messages()) == reader.message_count > 0
    assert hostile.run_cli("bag", "info", str(bag)).returncode == 0


def test_repair_keeps_later_chunks_when_the_chunk_defining_the_channels_is_damaged(tmp_path):
    bag = hostile.declared_size_bag(tmp_path / "bag")
    report = repair(bag)
    assert "declares" in report.rewritten[0].dropped
    with BagReader(bag) as reader:
        assert not reader.problems
        assert sum(1 for _ in reader.messages()) == reader.message_count > 2000  # of 2662


def test_repair_does_not_replace_a_file_with_one_that_does_not_read_back(tmp_path, monkeypatch):
    from dpm_ros.bag import recovery as recovery_mod

    bag, mcap = hostile.copy_bag(tmp_path / "bag")
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) - 100])  # killed: no summary
    before = mcap.read_bytes()
    real = recovery_mod._verify_rewrite

    def broken(tmp, path, kept):              # as if the writer had produced a damaged file
        tmp.write_bytes(tmp.read_bytes()[:200])
        real(tmp, path, kept)

    monkeypatch.setattr(recovery_mod, "_verify_rewrite", broken)
    with pytest.raises(BagError, match="does not read back"):
        repair(bag)
    assert mcap.read_bytes() == before and not list(bag.glob(".*.repair"))


# ---- the limits leave real bags alone ------------------------------------------------------------
def test_limits_pass_every_bag_the_writer_makes(tmp_path, cdr):
    assert allowed_uncompressed(1 << 20) == MAX_CHUNK_UNCOMPRESSED or MAX_COMPRESSION_RATIO * (1 << 20) < MAX_CHUNK_UNCOMPRESSED
    for compression in ("zstd", "lz4", "none"):
        path = tmp_path / compression
        with BagWriter(path, compression=compression, chunk_size=4 << 20) as w:
            w.add_topic("/vehicle/odom", "nav_msgs/msg/Odometry")
            w.add_topic("/blank", "sensor_msgs/msg/JointState")
            for i in range(3000):             # odometry (zero covariances) and a constant message
                w.write("/vehicle/odom", cdr.odom(i), 10**18 + i * 10**7)
                w.write("/blank", cdr.joints(0), 10**18 + i * 10**7 + 1)
        with BagReader(path) as reader:
            assert not reader.problems and sum(1 for _ in reader.messages()) == 6000
        assert not repair(path).rewritten


def test_writer_refuses_chunks_the_reader_would_refuse(tmp_path):
    with pytest.raises(BagError, match="chunk_size"):
        BagWriter(tmp_path / "b", chunk_size=MAX_CHUNK_UNCOMPRESSED + 1)


def test_sample_bags_pass_the_limits():
    for bag in sorted(hostile.SAMPLE_BAG.parent.iterdir()):
        if bag.is_dir():
            with BagReader(bag) as reader:
                assert not reader.problems and sum(1 for _ in reader.messages()) == reader.message_count


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_metadata_yaml_as_a_fifo_is_refused(tmp_path):
    bag, _ = hostile.copy_bag(tmp_path / "bag")
    (bag / "metadata.yaml").unlink()
    os.mkfifo(bag / "metadata.yaml")
    with pytest.raises(BagError, match="FIFO"):
        BagReader(bag).open()


def test_a_fifo_given_as_the_mcap_itself_is_refused(tmp_path):
    os.mkfifo(tmp_path / "x.mcap")
    hostile.assert_one_line_error(hostile.run_cli("bag", "info", str(tmp_path / "x.mcap")), "bag info",
                                  "x.mcap is a FIFO")


def test_campaign_yaml_is_read_like_bag_metadata(tmp_path):
    from dpm_ros.data.from_bags import episodes_from_folder, read_campaign

    folder = tmp_path / "runs"
    hostile.copy_bag(folder / "000_zigzag_mu0.60")
    (folder / "campaign.yaml").write_text("a: &a [1, 2, 3]\nb: [*a, *a, *a]\nepisodes: []\n")
    with pytest.raises(BagError, match="aliases are not allowed"):
        episodes_from_folder(folder)
    (folder / "campaign.yaml").unlink()
    os.mkfifo(folder / "campaign.yaml")
    out = hostile.run_cli(*_train(folder, tmp_path / "cache", tmp_path)[:-2], "--cache-dir", "")
    hostile.assert_one_line_error(out, "train", "campaign.yaml is a FIFO")
    (folder / "campaign.yaml").unlink()
    (folder / "campaign.yaml").write_text("episodes:\n- {name: 000_zigzag_mu0.60, mu: 0.6}\n")
    assert read_campaign(folder)["episodes"][0]["mu"] == 0.6
    assert episodes_from_folder(folder)[0].meta["mu"] == 0.6


def test_the_docs_state_the_limits_the_code_has():
    from dpm_ros import limits

    def size(n: int) -> str:
        return f"{n >> 20} MiB" if n >= 1 << 20 else f"{n >> 10} KiB"

    bags_md = (hostile.ROOT / "msg_docs" / "bags.md").read_text()
    for name, text in (("MAX_CHUNK_UNCOMPRESSED", size(limits.MAX_CHUNK_UNCOMPRESSED)),
                       ("MAX_COMPRESSION_RATIO", f"{limits.MAX_COMPRESSION_RATIO} : 1"),
                       ("RATIO_FLOOR_BYTES", size(limits.RATIO_FLOOR_BYTES)),
                       ("MAX_EMPTY_RECORDS", str(limits.MAX_EMPTY_RECORDS)),
                       ("MAX_METADATA_BYTES", size(limits.MAX_METADATA_BYTES))):
        assert f"`{name}` = {text}" in bags_md, name
    readme = " ".join((hostile.ROOT / "README.md").read_text().split())
    assert f"at most {size(limits.MAX_MODEL_FILE_BYTES)}" in readme
    assert (f"`history` 1…{limits.MAX_HISTORY}, 1…{limits.MAX_HIDDEN_LAYERS} hidden layers of "
            f"1…{limits.MAX_HIDDEN_WIDTH} units, `substeps` 1…{limits.MAX_SUBSTEPS}") in readme
