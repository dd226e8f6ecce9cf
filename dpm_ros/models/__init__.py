"""Learned vehicle models (torch, no ROS): the FF-NN baseline and the Deep Pacejka Model (DPM).

Both map a history of H (state, action) pairs to the state residual x_{t+1} − x_t over Δt.  The DPM
routes its last layer through a Pacejka layer and a bicycle-model layer, so its lateral tire forces
and the rear cornering-stiffness risk metric ΔCα come out of the forward pass (``latent``).
"""

from dpm_ros.models.config import ModelConfig, VehicleConstants
from dpm_ros.models.dpm import DeepPacejkaModel, Latent
from dpm_ros.models.ffnn import FeedForwardModel
from dpm_ros.models.io import ModelFileError, build_model, load_model, save_model

__all__ = [
    "DeepPacejkaModel",
    "FeedForwardModel",
    "Latent",
    "ModelConfig",
    "ModelFileError",
    "VehicleConstants",
    "build_model",
    "load_model",
    "save_model",
]
