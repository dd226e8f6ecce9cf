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


@dataclass
class ControlOutput:
    steer: float
    v_des: float
    v_ref: float
    plan: PlanResult


class DrivingController:
    def __init__(self, model: torch.nn.Module, costs: CostFunction, config: SMPPIConfig,
                 risk: RiskSpeedLaw | None, v_ref: float) -> None:
        """``risk`` None: fixed ``v_ref`` (the paper's FF-NN and DPM); else v_ref from ΔCα (DPM-R)."""
        self.model = model.to(device=config.device, dtype=getattr(torch, config.dtype)).eval()
        history = getattr(model, "config", None)
        self.history = StateHistory(length=history.history if history else 4, dt=config.dt)
        self.smppi = SMPPI(self.model, costs, config)
        self.risk = risk
        self.v_ref_fixed = float(v_ref)

    def enable_compile(self) -> None:
        """Fuse the model's rollout step with ``torch.compile`` (first plan compiles: seconds)."""
        import torch

        step = getattr(self.model, "rollout_step", None)
        if step is not None:
            self.model.rollout_step = torch.compile(step, dynamic=False)
        else:
            self.smppi.model = torch.compile(self.model, dynamic=False)

    def reset(self) -> None:
        self.history.reset()
        self.smppi.reset()

    def v_ref(self, delta_c_alpha: float | None) -> float:
        if self.risk is None:
            return self.v_ref_fixed
        return self.risk(0.0 if delta_c_alpha is None else delta_c_alpha)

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
