"""The driving controller without ROS: history + SMPPI + (for DPM-R) the risk-aware speed law.

``step`` is what the ``smppi_controller`` node calls once per odometry message; the in-process
experiments call it the same way, so the graph in lockstep and in-process give the same commands.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from dpm_ros.control.history import StateHistory
from dpm_ros.mppi.config import SMPPIConfig
from dpm_ros.mppi.costs import CostFunction
from dpm_ros.mppi.risk import RiskSpeedLaw
from dpm_ros.mppi.smppi import SMPPI, PlanResult


# Inductor's pattern matcher folds each layer's bias add back into addmm, whose broadcast bias costs
# a full (K, width) copy per layer on CPU; without it the bias rides in the fused elementwise
# kernels (≈10 % of a K = 2048 rollout step, measured with ``dpm-ros bench controller``).
COMPILE_OPTIONS = {"pattern_matcher": False}


@dataclass
class ControlOutput:
    steer: float
    v_des: float
    v_ref: float
    plan: PlanResult


class DrivingController:
    def __init__(self, model: torch.nn.Module, costs: CostFunction, config: SMPPIConfig,
                 risk: RiskSpeedLaw | None, v_ref: float, v_ref_rise: float = 0.2) -> None:
        """``risk`` None: fixed ``v_ref`` (the paper's FF-NN and DPM); else v_ref from ΔCα (DPM-R).

        DPM-R's v_ref falls at once when ΔCα rises but climbs back at most ``v_ref_rise`` [m/s²]:
        ΔCα is 0 whenever the slip is too small to show the friction (on a straight, or between
        two slides), and an instant return to v_max there makes the speed oscillate.
        """
        self.model = model.to(device=config.device, dtype=getattr(torch, config.dtype)).eval()
        model_cfg = getattr(model, "config", None)
        self.history = StateHistory(length=model_cfg.history if model_cfg else 4, dt=config.dt)
        self.smppi = SMPPI(self.model, costs, config)
        self.risk = risk
        self.v_ref_fixed = float(v_ref)
        self.v_ref_rise = float(v_ref_rise)
        self._v_ref_prev: float | None = None

    def enable_compile(self) -> bool:
        """Fuse the model step with ``torch.compile`` and compile it now (seconds) on a dummy plan.

        Returns False (and stays eager) when compiling fails, e.g. without a C compiler.  The
        sampling generator is re-seeded afterwards, so the warm-up leaves no trace in the results.
        """
        import logging

        eager_step = getattr(self.model, "rollout_step", None)
        eager_model = self.smppi.model
        # one compiled graph per (K, T, first/later step): several controllers in one process (the
        # benchmark, the experiments' jobs) would pass dynamo's default of 8 and fall back to eager
        torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, 64)
        try:
            if eager_step is not None:
                self.model.rollout_step = torch.compile(eager_step, dynamic=False, options=COMPILE_OPTIONS)
            else:
                self.smppi.model = torch.compile(self.model, dynamic=False, options=COMPILE_OPTIONS)
            self.warm_up()
            return True
        except Exception as err:  # noqa: BLE001 - any compiler failure: fall back to eager
            logging.getLogger("dpm_ros").warning("torch.compile failed (%s); running eager", str(err).splitlines()[0][:200])
            if eager_step is not None:
                self.model.rollout_step = eager_step
            self.smppi.model = eager_model
            self.warm_up()
            return False

    def warm_up(self) -> None:
        """One plan on a dummy state (compiles, allocates), then back to the initial state and seed."""
        h = torch.zeros((self.history.length, 5), dtype=torch.float64)
        h[:, 0] = h[:, 4] = 5.0
        # .trajectory too: the one-sample rollout of the published path has its own compiled shapes,
        # which would otherwise compile (seconds) inside the first control periods
        self.smppi.plan(h, torch.tensor([0.0, 0.0, 0.0], dtype=torch.float64), 5.0).trajectory
        self.smppi.reset()
        self.smppi.gen.manual_seed(self.smppi.config.seed)

    def reset(self) -> None:
        self.history.reset()
        self.smppi.reset()
        self._v_ref_prev = None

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
        if not self.history.is_contiguous_with(stamp_ns):
            self.smppi.reset(tuple(self.history.last_action))
        window = self.history.window(stamp_ns, state)
        v_ref = self.v_ref(delta_c_alpha)
        plan = self.smppi.plan(torch.as_tensor(window), torch.as_tensor(np.asarray(pose, dtype=np.float64)), v_ref,
                               n_rollouts=n_rollouts)
        steer, v_des = plan.action
        self.history.push(stamp_ns, state, (steer, v_des))
        return ControlOutput(steer, v_des, v_ref, plan)
