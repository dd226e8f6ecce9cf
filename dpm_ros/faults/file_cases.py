"""Fault cases that need no running graph: hostile bags and model files through the CLI and the
nodes, and node start failures.  Each runs the command a user would, in a subprocess, with a
wall-time limit and an RSS watch (:func:`dpm_ros.faults.measure.run_command`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

from dpm_ros.faults import hostile
from dpm_ros.faults.measure import CommandOutcome, console_script, run_command
from dpm_ros.faults.report import FaultResult

#: A refusal must come within this many seconds and below this RSS (the shipped model and a
#: 70-minute campaign load far below it); a hostile file that gets past them is a failure.
REFUSE_WITHIN_S = 20.0
REFUSE_BELOW_MB = 600.0
NODES = ("vehicle_simulator", "pi_controller", "dpm_estimator", "smppi_controller", "bag_recorder",
         "bag_player", "maneuver_driver", "profile_driver")

Case = Callable[[Path, Mapping[str, str]], FaultResult]


def refused(out: CommandOutcome) -> tuple[bool, str]:
    """A clean refusal: non-zero exit in time, one stderr line, no traceback, bounded memory."""
    lines = out.error_lines
    if out.timed_out:
        return False, f"still running after {out.wall_s:.0f} s (killed), peak {out.peak_rss_mb:.0f} MB"
    if out.over_memory:
        return False, f"killed past {out.peak_rss_mb:.0f} MB after {out.wall_s:.1f} s"
    said = lines[-1][:160] if lines else "(nothing on stderr)"
    if out.returncode == 0:
        return False, f"exit 0 (accepted): {said}"
    if out.traceback:
        return False, f"exit {out.returncode} with a traceback ({len(lines)} lines): {said}"
    ok = len(lines) == 1 and out.peak_rss_mb < REFUSE_BELOW_MB
    return ok, f"exit {out.returncode}, {len(lines)} stderr line(s): {said}"


def _refusal(case: str, group: str, expected: str, make: Callable[[Path], list[str]]) -> Case:
    def run(work: Path, env: Mapping[str, str]) -> FaultResult:
        folder = work / case
        folder.mkdir(parents=True, exist_ok=True)
        argv = make(folder)
        out = run_command(argv, timeout_s=REFUSE_WITHIN_S * 3, env=env, cwd=folder)
        ok, observed = refused(out)
        ok = ok and out.wall_s <= REFUSE_WITHIN_S
        return FaultResult(case, group, expected, observed, ok, out.wall_s, out.peak_rss_mb,
                           {"command": " ".join(Path(a).name if i == 0 else a for i, a in enumerate(argv))})
    run.__name__ = case
    return run


def _bag_in_folder(folder: Path, build: Callable[[Path], Path]) -> Path:
    """``build`` a hostile bag inside ``folder/data`` (train --data takes a folder of bags)."""
    data = folder / "data"
    data.mkdir(exist_ok=True)
    build(data / "bag")
    return data


def _dpm_ros(*args: str) -> list[str]:
    return [console_script("dpm-ros"), *args]


EXPECT_BAG = (f"refused: exit ≠ 0 within {REFUSE_WITHIN_S:.0f} s, one stderr line with the reason, "
              f"no traceback, peak RSS < {REFUSE_BELOW_MB:.0f} MB")

#: hostile bag -> (builder, the commands it is tried with).  ``bag info`` reads the summary only, so
#: a bag whose summary is intact (the 2^62 chunk) is legitimately described; reading it must refuse.
BAGS: dict[str, tuple[Callable[[Path], Path], tuple[str, ...]]] = {
    "zstd chunk bomb (16 kB → 512 MiB of zero records, declares 8 GiB)": (hostile.chunk_bomb_bag,
                                                                          ("info", "play", "train")),
    "chunk declaring 2^62 bytes": (hostile.declared_size_bag, ("play", "train")),
    "YAML aliases in metadata.yaml": (hostile.yaml_alias_bag, ("info", "play", "train")),
    "FIFO as .mcap": (hostile.fifo_bag, ("info", "train")),
    "symlink .mcap → /dev/urandom": (hostile.urandom_link_bag, ("info", "train")),
}

MODELS: dict[str, Callable[[Path], Path]] = {
    "model hidden [60000, 60000] (checksum recomputed)": hostile.huge_hidden_model,
    "model history 10^7 (checksum recomputed)": hostile.huge_history_model,
    "truncated model file": hostile.truncated_model,
}


def file_cases() -> Iterator[Case]:
    for what, (build, commands) in BAGS.items():
        if "info" in commands:
            yield _refusal(f"bag info: {what}", "files", EXPECT_BAG,
                           lambda f, b=build: _dpm_ros("bag", "info", str(b(f / "bag"))))
        if "play" in commands:
            yield _refusal(f"bag play: {what}", "files", EXPECT_BAG,
                           lambda f, b=build: _dpm_ros("bag", "play", str(b(f / "bag"))))
        if "train" in commands:
            yield _refusal(f"train --cache-dir: {what}", "files", EXPECT_BAG,
                       lambda f, b=build: _dpm_ros("train", "--model", "dpm", "--data", str(_bag_in_folder(f, b)),
                                                   "--out", str(f / "m.pt"), "--epochs", "1",
                                                   "--cache-dir", str(f / "cache")))
    yield repair_corrupt_chunk
    for what, build in MODELS.items():
        for node in ("dpm_estimator", "smppi_controller"):
            yield _refusal(f"{node} -p model:=<{what}>", "files", EXPECT_BAG,
                           lambda f, b=build, n=node: [console_script(n), "--ros-args", "-p",
                                                       f"model:={b(f / 'model.pt')}"])
        yield _refusal(f"evaluate --models <{what}>", "files", EXPECT_BAG,
                       lambda f, b=build: _dpm_ros("evaluate", "--models", str(b(f / "model.pt")), "--test",
                                                   str(hostile.sample_bag().parent), "--validation",
                                                   str(hostile.sample_bag().parent), "--out", str(f / "eval"),
                                                   "--cache-dir", ""))


def node_cases() -> Iterator[Case]:
    expect_node = "exit ≠ 0 within seconds, one line naming the reason (unknown: with the known names), no traceback"
    for node in NODES:
        yield _refusal(f"{node}: missing --params-file", "nodes", expect_node,
                       lambda f, n=node: [console_script(n), "--ros-args", "--params-file", str(f / "nope.yaml")])
        yield _refusal(f"{node}: unknown parameter no_such_param:=1", "nodes", expect_node,
                       lambda f, n=node: [console_script(n), "--ros-args", "-p", "no_such_param:=1"])


def repair_corrupt_chunk(work: Path, env: Mapping[str, str]) -> FaultResult:
    """``bag repair`` on a bag with a damaged chunk: either it says it cannot, or what it kept reads."""
    folder = work / "repair_corrupt_chunk"
    folder.mkdir(parents=True, exist_ok=True)
    bag = hostile.corrupt_chunk_bag(folder / "bag")
    rep = run_command(_dpm_ros("bag", "repair", str(bag)), timeout_s=60, env=env)
    import sys

    check = ("import sys; from dpm_ros.bag import BagReader\n"
             "with BagReader(sys.argv[1]) as b:\n    n = sum(1 for _ in b.messages())\nprint(n)")
    read = run_command([sys.executable, "-c", check, str(bag)], timeout_s=60, env=env)
    if rep.returncode == 0:
        ok = read.returncode == 0 and not read.traceback
        observed = (f"repair exit 0 ({(rep.stdout.strip().splitlines() or [''])[-1][:100]}); full read afterwards: "
                    + (f"{read.stdout.strip()} messages" if ok else f"failed: {(read.error_lines or [''])[-1][:100]}"))
    else:
        ok, observed = refused(rep)
        observed = "repair refused: " + observed
    return FaultResult("bag repair: damaged chunk", "files",
                       "repair keeps only what verifies (the repaired bag reads in full) or refuses in one line",
                       observed, ok, rep.wall_s + read.wall_s, max(rep.peak_rss_mb, read.peak_rss_mb))
