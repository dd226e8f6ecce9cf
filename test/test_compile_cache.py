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
def test_controller_compiles_into_the_model_cache(monkeypatch, tmp_path, caplog):
    """enable_compile points inductor at the model's folder before compiling and marks it afterwards;
    an AOT package that fails to build leaves the step to torch.compile (one WARN)."""
    from dpm_ros import compile_aot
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
    def no_aot(self, path, args):
        raise RuntimeError("no AOTInductor here")

    monkeypatch.setattr(ctl_mod.torch, "compile", fake_compile)
    monkeypatch.setattr(compile_aot.AOTStep, "_compile", no_aot)
    cache = ctl.compile_cache()
    assert cache.path.parent == tmp_path and not cache.warm
    with caplog.at_level("WARNING", logger="dpm_ros"):
        assert ctl.enable_compile()
    assert seen["dir"] == str(cache.path / "inductor")
    assert [r.getMessage() for r in caplog.records] == ["AOTInductor step failed (no AOTInductor here); torch.compile for this shape"]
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


class Stepper(torch.nn.Module):
    """A model step with a carry like the DPM's: ``(history, carry) -> (residual, carry)``."""

    def __init__(self, seed: int = 0):
        super().__init__()
        torch.manual_seed(seed)
        self.layer = torch.nn.Linear(10, 3)

    def rollout_step(self, history, carry):
        z = torch.tanh(self.layer(history.reshape(history.shape[0], -1)))
        a = z[:, 0] if carry is None else 0.5 * (carry[0] + z[:, 0])
        return z, (a, None)


def test_aot_signature_tells_shapes_strides_and_carry_apart():
    from dpm_ros.compile_aot import signature

    buf = torch.zeros(6, 5, 8)
    window = buf[1:3].permute(2, 0, 1)                  # the rollout's (K, H, 5) view
    assert signature((window, None)) == signature((buf[3:5].permute(2, 0, 1), None))
    assert signature((window, None)) != signature((window.contiguous(), None))      # strides
    assert signature((window, None)) != signature((window[:4], None))               # K
    a = torch.zeros(8)
    assert signature((window, None)) != signature((window, (a, None)))              # first / later step
    assert signature((window, (a, None))) != signature((window, (a, a)))
    with pytest.raises(TypeError):
        signature((window, "x"))


def test_aot_step_without_package_or_failing_takes_the_fallback(tmp_path, caplog):
    """No package and not compiling: torch.compile's step; an export failure: fallback with one WARN."""
    from dpm_ros.compile_aot import AOTStep

    m = Stepper()
    calls = []

    def fallback(*args):
        calls.append(args)
        return m.rollout_step(*args)

    h = torch.ones(4, 2, 5)
    step = AOTStep(m, m.rollout_step, tmp_path / "aot", fallback, compile_missing=False)
    step(h, None)
    step(h, None)
    assert len(calls) == 2 and not step.compiled and not list(tmp_path.glob("**/*.pt2"))

    def never(path, args):
        raise AssertionError("compiled although TORCH_COMPILE_DISABLE=1")

    step = AOTStep(m, m.rollout_step, tmp_path / "aot", fallback)
    step._compile = never
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TORCH_COMPILE_DISABLE", "1")
        step(h, None)
    assert len(calls) == 3

    def broken(path, args):
        raise RuntimeError("no compiler\nmore")

    step = AOTStep(m, m.rollout_step, tmp_path / "aot", fallback)
    step._compile = broken
    with caplog.at_level("WARNING", logger="dpm_ros"):
        out, _ = step(h, None)
        step(h, None)
    assert torch.equal(out, m.rollout_step(h, None)[0]) and len(calls) == 5
    assert [r.getMessage() for r in caplog.records] == ["AOTInductor step failed (no compiler); torch.compile for this shape"]


@pytest.mark.long
def test_aot_packages_load_in_a_new_process_and_a_new_model_compiles(tmp_path):
    """Real AOTInductor compiles: a fresh process (empty /tmp) loads the packages, same outputs as eager."""
    script = textwrap.dedent("""
        import json, sys, torch
        sys.path.insert(0, sys.argv[2])
        from test_compile_cache import Stepper
        from dpm_ros.compile_aot import AOTStep
        from dpm_ros.compile_cache import for_model
        m = Stepper(int(sys.argv[1]))
        c = for_model(m)
        step = AOTStep(m, m.rollout_step, c.path / "aot", fallback=None)
        buf = torch.randn(6, 5, 8, generator=torch.Generator().manual_seed(3))
        h = buf[1:3].permute(2, 0, 1)
        with torch.no_grad():
            first, carry = step(h, None)
            later, _ = step(h, carry)
            e_first, e_carry = m.rollout_step(h, None)
            e_later, _ = m.rollout_step(h, e_carry)
        rel = max(float((a - b).abs().max() / b.abs().max()) for a, b in
                  ((first, e_first), (carry[0], e_carry[0]), (later, e_later)))
        print(json.dumps({"path": str(c.path), "compiled": len(step.compiled), "loaded": len(step.loaded),
                          "rel": rel, "none_kept": carry[1] is None}))
    """)
    outs = []
    for i, seed in enumerate((0, 0, 1)):
        (tmp_path / f"tmp{i}").mkdir()
        env = dict(os.environ, DPM_ROS_CACHE_DIR=str(tmp_path / "cache"), TMPDIR=str(tmp_path / f"tmp{i}"))
        env.pop("TORCHINDUCTOR_CACHE_DIR", None)
        done = subprocess.run([sys.executable, "-c", script, str(seed), os.path.dirname(__file__)], env=env,
                              capture_output=True, text=True, timeout=1200, check=False)
        assert done.returncode == 0, done.stderr[-3000:]
        outs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    assert (outs[0]["compiled"], outs[0]["loaded"]) == (2, 0)          # first start: first + later step
    assert (outs[1]["compiled"], outs[1]["loaded"]) == (0, 2)          # second start: loads, no compile
    assert outs[1]["path"] == outs[0]["path"] and outs[2]["path"] != outs[0]["path"]
    assert (outs[2]["compiled"], outs[2]["loaded"]) == (2, 0)          # new weights: compiles again
    assert all(o["rel"] <= 1e-6 and o["none_kept"] for o in outs), outs


@pytest.mark.long
def test_controller_second_start_loads_the_packages_and_plans_as_eager(monkeypatch, tmp_path):
    """enable_compile: the first controller compiles one package per call shape, a second one only loads
    them (no tracing), and both plan what the eager controller plans (1e-6 relative)."""
    from dpm_ros.mppi.settings import build_controller, load_controller_settings
    from dpm_ros.track import load_track

    monkeypatch.setenv(cc.ENV_DIR, str(tmp_path))
    v = load_controller_settings(overrides={"samples": 16, "horizon": 4, "threads": 1})
    track = load_track(v["track"])
    h = torch.zeros((4, 5), dtype=torch.float64)
    h[:, 0], h[:, 3], h[:, 4] = 6.0, 0.05, 6.0
    pose = torch.tensor([0.0, -1.0, 0.1], dtype=torch.float64)

    def plans(ctl):
        out = [ctl.smppi.plan(h, pose, 8.0) for _ in range(2)]
        return torch.cat([torch.cat([p.actions.reshape(-1), p.trajectory.reshape(-1)]) for p in out])

    eager = plans(build_controller({**v, "compile": False}, track))
    steps = []
    for _ in range(2):
        ctl = build_controller(v, track, compile_now=False)
        assert ctl.enable_compile()
        steps.append(ctl.model.rollout_step)
        got = plans(ctl)
        assert float((got - eager).abs().max() / eager.abs().max()) <= 1e-6
    assert len(steps[0].compiled) == 4 and not steps[0].loaded        # K and 1 sample, first and later step
    assert not steps[1].compiled and sorted(steps[1].loaded) == sorted(steps[0].compiled)
    assert all(r is not steps[1].fallback for r in steps[1].runners.values())


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here: the AOT packages on cuda are untested")
@pytest.mark.long
def test_aot_step_on_cuda(tmp_path):
    from dpm_ros.compile_aot import AOTStep

    m = Stepper().cuda()
    step = AOTStep(m, m.rollout_step, tmp_path, fallback=None)
    h = torch.randn(8, 2, 5, device="cuda")
    with torch.no_grad():
        got, _ = step(h, None)
        want, _ = m.rollout_step(h, None)
    assert step.compiled and torch.allclose(got, want, rtol=1e-6, atol=1e-7)


def test_startup_bench_with_a_filled_cache_reports_next_starts_only(monkeypatch, tmp_path):
    """--cache-dir already filled: no 'first start' figure, every start counts as a next start."""
    import argparse

    from dpm_ros.cli import bench_startup

    starts = iter([("hit", 9.0), ("hit", 7.0), ("hit", 8.0)])

    def fake_start(env, model, timeout):
        cache, ready = next(starts)
        return {"ready_s": ready, "node_compile_s": 0.2, "compile_from_s": 1.0, "cache": cache}

    monkeypatch.setattr(bench_startup, "start_once", fake_start)
    args = argparse.Namespace(next_starts=2, model="dpm", timeout=10.0, cache_dir=tmp_path, json=tmp_path / "s.json")
    assert bench_startup.run_startup(args) == 0
    res = json.loads((tmp_path / "s.json").read_text())
    assert res["first_start_s"] is None and res["next_start_s"] == 8.0
    assert res["runs"][0]["start"] == "start 1 (cache given)"
