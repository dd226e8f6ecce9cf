"""The controller's persistent torch.compile cache (dpm_ros.compile_cache): where, keyed by what, used."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest
import torch

from dpm_ros import compile_cache as cc


class Tiny(torch.nn.Module):
    def __init__(self, seed: int = 0):
        super().__init__()
        torch.manual_seed(seed)
        self.layer = torch.nn.Linear(3, 2)

    def forward(self, x):
        return torch.tanh(self.layer(x))


def test_root_follows_env(monkeypatch, tmp_path):
    monkeypatch.delenv(cc.ENV_DIR, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cc.cache_root() == tmp_path / "xdg" / "dpm_ros" / "compile"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cc.cache_root() == tmp_path / "home" / ".cache" / "dpm_ros" / "compile"
    monkeypatch.setenv(cc.ENV_DIR, str(tmp_path / "mine"))
    assert cc.cache_root() == tmp_path / "mine"


def test_key_changes_with_model_torch_and_device(monkeypatch, tmp_path):
    a = cc.for_model(Tiny(0), root=tmp_path)
    assert a.path == cc.for_model(Tiny(0), root=tmp_path).path          # same weights: same folder
    assert a.path.parent == tmp_path and a.path.name.startswith("tiny-")
    assert a.path != cc.for_model(Tiny(1), root=tmp_path).path          # new weights: compile again
    assert a.path != cc.for_model(Tiny(0), device="cuda", root=tmp_path).path
    assert a.path != cc.for_model(Tiny(0), dtype="float64", root=tmp_path).path
    assert a.path != cc.for_model(Tiny(0), options={"pattern_matcher": True}, root=tmp_path).path
    monkeypatch.setattr(torch, "__version__", "9.9.9")
    assert a.path != cc.for_model(Tiny(0), root=tmp_path).path          # new torch: compile again


def test_activate_mark_and_describe(monkeypatch, tmp_path):
    monkeypatch.delenv("TORCHINDUCTOR_CACHE_DIR", raising=False)
    c = cc.for_model(Tiny(0), root=tmp_path)
    assert not c.warm and "first start" in cc.describe(c) and str(c.path) in cc.describe(c)
    assert c.activate()
    assert os.environ["TORCHINDUCTOR_CACHE_DIR"] == str(c.path / "inductor")
    c.mark_compiled(12.5)
    c.mark_compiled(1.5)
    info = json.loads((c.path / cc.MARKER).read_text())
    assert info["seconds"] == 1.5 and info["first_seconds"] == 12.5 and info["torch"] == torch.__version__
    assert c.warm and cc.describe(c).startswith("loading the compiled model step")


def test_prune_keeps_newest_and_never_foreign_folders(tmp_path):
    (tmp_path / "photos").mkdir()                       # the user's own folder under $DPM_ROS_CACHE_DIR
    made = []
    for i in range(5):
        c = cc.for_model(Tiny(i), root=tmp_path)
        c.activate()
        c.mark_compiled(1.0)
        os.utime(c.path / cc.MARKER, (1000 + i, 1000 + i))
        made.append(c.path)
    removed = cc.prune(tmp_path, keep=2)
    assert sorted(removed) == sorted(made[:3])
    assert (tmp_path / "photos").is_dir() and all(p.is_dir() for p in made[3:])


@pytest.mark.long
def test_controller_compiles_into_the_model_cache(monkeypatch, tmp_path):
    """enable_compile points inductor at the model's folder before compiling and marks it afterwards."""
    from dpm_ros.mppi import controller as ctl_mod
    from dpm_ros.mppi.settings import build_controller, load_controller_settings
    from dpm_ros.track import load_track

    monkeypatch.setenv(cc.ENV_DIR, str(tmp_path))
    seen = {}

    def fake_compile(fn, **kw):
        seen["dir"] = os.environ.get("TORCHINDUCTOR_CACHE_DIR")
        return fn

    v = load_controller_settings(overrides={"samples": 16, "horizon": 5})
    ctl = build_controller(v, load_track(v["track"]), compile_now=False)
    monkeypatch.setattr(ctl_mod.torch, "compile", fake_compile)
    cache = ctl.compile_cache()
    assert cache.path.parent == tmp_path and not cache.warm
    assert ctl.enable_compile()
    assert seen["dir"] == str(cache.path / "inductor")
    assert ctl.compile_cache().warm


@pytest.mark.long
def test_second_process_loads_from_the_cache(tmp_path):
    """A real compile in one process, then a fresh process (empty /tmp) loads it from the cache folder."""
    script = textwrap.dedent("""
        import json, sys, torch
        from torch._dynamo.utils import counters
        from dpm_ros.compile_cache import for_model
        torch.manual_seed(0)
        m = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.Tanh())
        c = for_model(m)
        c.activate()
        f = torch.compile(m, dynamic=False)
        f(torch.ones(2, 3))
        c.mark_compiled(0.0)
        print(json.dumps({"path": str(c.path), **dict(counters["inductor"])}))
    """)
    outs = []
    for i in range(2):
        env = dict(os.environ, DPM_ROS_CACHE_DIR=str(tmp_path / "cache"))
        env.pop("TORCHINDUCTOR_CACHE_DIR", None)
        if i:  # the second start after a reboot: nothing left in /tmp (the first reuses its headers)
            (tmp_path / "tmp").mkdir()
            env["TMPDIR"] = str(tmp_path / "tmp")
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        outs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    assert outs[0]["path"] == outs[1]["path"]
    assert outs[0].get("fxgraph_cache_miss", 0) >= 1 and not outs[0].get("fxgraph_cache_hit")
    assert outs[1].get("fxgraph_cache_hit", 0) >= 1 and not outs[1].get("fxgraph_cache_miss"), outs


def test_startup_bench_reads_the_node_lines():
    """dpm-ros bench startup: the cache verdict is the first line's, not the later progress lines'."""
    from dpm_ros.cli.bench_startup import note_line

    out: dict = {}
    lines = ["[INFO] [smppi_controller]: loading the compiled model step from the cache /c/x (compiled before) ...\n",
             "[INFO] [smppi_controller]: still compiling the model step (15 s) ...\n",
             "[INFO] [smppi_controller]: model step compiled: ready after 21.5 s\n"]
    assert [note_line(out, line, 2.0 + i) for i, line in enumerate(lines)] == [False, False, True]
    assert out["cache"] == "hit" and out["compile_from_s"] == 2.0
    assert out["ready_s"] == 4.0 and out["node_compile_s"] == 21.5
    with pytest.raises(RuntimeError, match="torch.compile failed"):
        note_line({}, "[WARN] [smppi_controller]: torch.compile failed: running eager (slower)\n", 1.0)
