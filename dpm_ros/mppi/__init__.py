"""Smooth MPPI (input lifting) over a learned vehicle model, its costs and the risk-aware speed law.

No ROS here: ``smppi.SMPPI`` is plain torch, batched over K samples on CPU or CUDA.
"""

from dpm_ros.mppi.config import SMPPIConfig
from dpm_ros.mppi.risk import RiskSpeedLaw
from dpm_ros.mppi.smppi import SMPPI, PlanResult

__all__ = ["PlanResult", "RiskSpeedLaw", "SMPPI", "SMPPIConfig"]
