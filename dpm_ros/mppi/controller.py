"""The driving controller without ROS: history + SMPPI + (for DPM-R) the risk-aware speed law.

``step`` is what the ``smppi_controller`` node calls once per odometry message; the in-process
experiments call it the same way, so the graph in lockstep and in-process give the same commands.

Failure paths (``ControlOutput.fallback``, counted in ``DrivingController.fallbacks``):
``"infeasible"`` — no sample had a finite cost, the previous plan shifted is applied (SMPPI);
``"non_finite_input"`` — state, pose, stamp or v_ref not finite: no plan; the steering follows
the safe stop's law (:meth:`dpm_ros.control.safe_stop.SafeStop.steering`: the path curvature at
the cut held, a yaw rate beyond it damped; held where vx, vy, r are not measurable) and v_des
ramps down at ``fallback_decel`` (the safe stop through the PI); the history restarts.  Never a
NaN command.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np
import torch

from dpm_ros.control.history import StateHistory
from dpm_ros.control.safe_stop import SafeStop, SafeStopConfig
from dpm_ros.mppi.anytime import AnytimePolicy
from dpm_ros.mppi.config import SMPPIConfig
from dpm_ros.mppi.costs import CostFunction
from dpm_ros.mppi.risk import RiskSpeedLaw
from dpm_ros.mppi.smppi import SMPPI, PlanResult

# Inductor's pattern matcher folds each layer's bias add back into addmm, whose broadcast bias costs
# a full (K, width) copy per layer on CPU; without it the bias rides in the fused elementwise
# kernels (≈10 % of a K = 2048 rollout step, measured with ``dpm-ros bench controller``).
COMPILE_OPTIONS = {"pattern_matcher": False}
#: in the cache key: a change to how the AOT packages are made (dpm_ros.compile_aot) starts a new folder
AOT_VERSION = 1


#: the failure reasons ``ControlOutput.fallback`` may carry (None: a normal plan)
FALLBACKS = ("infeasible", "non_finite_input")


@dataclass
class ControlOutput:
    steer: float
    v_des: float
    v_ref: float
    plan: PlanResult | None            # None on a non-finite input (no plan was made)
    fallback: str | None = None        # None or one of FALLBACKS


class DrivingController:
    def __init__(self, model: torch.nn.Module, costs: CostFunction, config: SMPPIConfig,
                 risk: RiskSpeedLaw | None, v_ref: float, v_ref_rise: float = 0.2,
                 fallback_decel: float = 3.0) -> None:
        """``risk`` None: fixed ``v_ref`` (the paper's FF-NN and DPM); else v_ref from ΔCα (DPM-R).

        DPM-R's v_ref falls at once when ΔCα rises but climbs back at most ``v_ref_rise`` [m/s²]:
        ΔCα is 0 whenever the slip is too small to show the friction (on a straight, or between
        two slides), and an instant return to v_max there makes the speed oscillate.
        ``fallback_decel`` [m/s²]: how fast v_des falls while the input is non-finite.
        """
        self.model = model.to(device=config.device, dtype=getattr(torch, config.dtype)).eval()
        model_cfg = getattr(model, "config", None)
        self.history = StateHistory(length=model_cfg.history if model_cfg else 4, dt=config.dt)
        self.smppi = SMPPI(self.model, costs, config)
        self.risk = risk
        self.v_ref_fixed = float(v_ref)
        self.v_ref_rise = float(v_ref_rise)
        self._v_ref_prev: float | None = None
        self.fallback_decel = float(fallback_decel)
        self.fallbacks: Counter[str] = Counter({name: 0 for name in FALLBACKS})
        # the non-finite-input fallback's steering: the safe stop's law (one law, msg_docs/failsafe.md)
        self.safe_stop = SafeStop(SafeStopConfig(max_steer=float(config.steer_limit)))
        self._last_state: np.ndarray | None = None     # the newest finite (vx, vy, r) planned on
        # realtime only (trigger timer): K per plan from the measured cycle; None = always config.samples
        self.anytime: AnytimePolicy | None = None
        self._clock = time.perf_counter

    # ---- deadline keeping (realtime only; dpm_ros.mppi.anytime) --------------------------------------
    def enable_anytime(self, policy: AnytimePolicy, clock=time.perf_counter) -> None:
        """Plan with the policy's K from now on, timing each step with ``clock`` (tests: a fake one).

        Call it before :meth:`enable_compile` / :meth:`warm_up`, so every rung is compiled at start."""
        if policy.samples != self.smppi.config.samples:
            raise ValueError(f"anytime policy for K={policy.samples}, controller has K={self.smppi.config.samples}")
        self.anytime = policy
        self._clock = clock

    def k_ladder(self) -> tuple[int, ...]:
        """Every K a plan may use: the policy's rungs, or just ``samples`` (what the warm-up compiles)."""
        return self.anytime.ladder if self.anytime is not None else (self.smppi.config.samples,)

    def enable_compile(self) -> bool:
        """Compile the model step now (a first start: a minute or more) or load it from the cache (seconds).

        The model's ``rollout_step`` runs as AOTInductor packages in the model's cache folder
        (:mod:`dpm_ros.compile_aot`): the warm-up plan compiles one per call shape on a first
        start and loads them on the next ones (no tracing).  A shape without a package, or one
        that fails to export, runs ``torch.compile``; returns False (and stays eager) when that
        fails too, e.g. without a C compiler.  The sampling generator is re-seeded afterwards, so
        the warm-up leaves no trace in the results.
        """
        import logging
        import time

        from dpm_ros.compile_aot import AOTStep, lazy_compile

        eager_step = getattr(self.model, "rollout_step", None)
        eager_model = self.smppi.model
        # a persistent cache folder per model (dpm_ros.compile_cache): the AOT packages and
        # inductor's own caches (for the torch.compile fallback)
        cache = self.compile_cache()
        cache.activate()
        started = time.monotonic()
        try:
            if eager_step is not None:
                aot = AOTStep(self.model, eager_step, cache.path / "aot", lazy_compile(eager_step, COMPILE_OPTIONS),
                              options=COMPILE_OPTIONS)
                self.model.rollout_step = aot
            else:
                self.smppi.model = lazy_compile(self.model, COMPILE_OPTIONS)
            self.warm_up()
            if eager_step is not None:
                aot.compile_missing = False   # a new shape later (samples changed) takes torch.compile
            cache.mark_compiled(time.monotonic() - started)
            return True
        except Exception as err:  # noqa: BLE001 - any compiler failure: fall back to eager
            logging.getLogger("dpm_ros").warning("torch.compile failed (%s); running eager", str(err).splitlines()[0][:200])
            if eager_step is not None:
                self.model.rollout_step = eager_step
            self.smppi.model = eager_model
            self.warm_up()
            return False

    def compile_cache(self):
        """The persistent compile cache of this model step (a :class:`dpm_ros.compile_cache.CompileCache`)."""
        from dpm_ros.compile_cache import for_model

        return for_model(self.model, self.smppi.config.device, self.smppi.config.dtype,
                         {**COMPILE_OPTIONS, "aot_packages": AOT_VERSION})

    def warm_up(self) -> None:
        """One plan on a dummy state (compiles, allocates), then back to the initial state and seed."""
        h = torch.zeros((self.history.length, 5), dtype=torch.float64)
        h[:, 0] = h[:, 4] = 5.0
        # .trajectory too: the one-sample rollout of the published path has its own compiled shapes,
        # which would otherwise compile (seconds) inside the first control periods
        for k in self.k_ladder():     # one compiled graph per K (static shapes): every rung, now
            self.smppi.plan(h, torch.tensor([0.0, 0.0, 0.0], dtype=torch.float64), 5.0, samples=k).trajectory
            self.smppi.reset()
        self.smppi.gen.manual_seed(self.smppi.config.seed)

    def reset(self) -> None:
        self.history.reset()
        self.smppi.reset()
        self._v_ref_prev = None
        self.safe_stop.stop()
        self._last_state = None

    def v_ref(self, delta_c_alpha: float | None) -> float:
        if self.risk is None:
            return self.v_ref_fixed
        v = self.risk(0.0 if delta_c_alpha is None else delta_c_alpha)
        if self._v_ref_prev is not None:
            v = min(v, self._v_ref_prev + self.v_ref_rise * self.smppi.config.dt)
        self._v_ref_prev = v
        return v

    def step(self, stamp_ns: int, state, pose, delta_c_alpha: float | None = None,
             n_rollouts: int = 0) -> ControlOutput:
        """Commands answering the state at ``stamp_ns`` (vx, vy, r) and pose (x, y, yaw)."""
        t0 = self._clock()
        x = _floats(state, 3)
        p = _floats(pose, 3)
        if x is None or p is None or not isinstance(stamp_ns, (int, np.integer)):
            return self.fallback(delta_c_alpha, x)
        if not self.history.is_contiguous_with(stamp_ns):
            self.smppi.reset(tuple(self.history.last_action))
        window = self.history.window(stamp_ns, x)
        v_ref = self.v_ref(delta_c_alpha)
        if not math.isfinite(v_ref):
            return self.fallback(delta_c_alpha, x)
        policy = self.anytime
        if policy is None:
            plan = self.smppi.plan(torch.as_tensor(window), torch.as_tensor(p), v_ref, n_rollouts=n_rollouts)
        else:
            k = policy.k
            plan = self.smppi.plan(torch.as_tensor(window), torch.as_tensor(p), v_ref, n_rollouts=n_rollouts,
                                   samples=k)
            policy.update(self._clock() - t0, k)    # this cycle (history, plan) sets the next K
        steer, v_des = plan.action
        self.safe_stop.stop()                          # planning again: a fallback's stop is over
        self._last_state = x
        self.history.push(int(stamp_ns), x, (steer, v_des))
        if plan.fallback is not None:
            self.fallbacks[plan.fallback] += 1
        return ControlOutput(steer, v_des, v_ref, plan, plan.fallback)

    def fallback(self, delta_c_alpha: float | None = None, state=None) -> ControlOutput:
        """The answer to a non-finite input: the safe stop's steering law from the measured (vx, vy, r)
        ``state`` (its finite part: a NaN pose still leaves the yaw rate measurable; none, the
        angle is held), v_des one period lower at ``fallback_decel``.

        The stop starts at the first fallback from that state (else the last one planned on) and
        the last command's steering; it ends with the next plan."""
        self.fallbacks["non_finite_input"] += 1
        steer, v_des = (float(a) for a in self.history.last_action)
        if not (math.isfinite(steer) and math.isfinite(v_des)):
            steer, v_des = 0.0, 0.0
        cfg = self.smppi.config
        steer = min(max(steer, -cfg.steer_limit), cfg.steer_limit)
        x = _floats(state, 3) if state is not None else None
        stop = self.safe_stop
        if not stop.active:
            if stop.config.max_steer != cfg.steer_limit:
                stop.config = SafeStopConfig(max_steer=float(cfg.steer_limit))
            cut = x if x is not None else self._last_state
            vx0, vy0, r0 = cut if cut is not None else (v_des, 0.0, 0.0)
            stop.start(vx0, vy0, r0, steer)
        vx1, vy1, r1 = x if x is not None else (math.nan,) * 3
        steer = stop.steering(vx1, vy1, r1, cfg.dt)
        v_des = min(max(v_des - self.fallback_decel * cfg.dt, cfg.speed_min), cfg.speed_max)
        self.history.reset()
        self.history.last_action = np.array([steer, v_des])
        v_ref = self.v_ref_fixed if self._v_ref_prev is None else self._v_ref_prev
        return ControlOutput(steer, v_des, v_ref, None, "non_finite_input")


def _floats(values, n: int) -> np.ndarray | None:
    """``values`` as n finite floats, or None (wrong length, not numbers, non-finite)."""
    try:
        a = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return None
    return a[:n] if a.size >= n and np.all(np.isfinite(a[:n])) else None
