"""Datasets for training (no ROS): episodes of (state, action) at 10 Hz -> H-step histories and
residual targets, split 7:3 by episode segment, with ground truth carried for evaluation only."""

from dpm_ros.data.dataset import DatasetSettings, SplitArrays, TrainTestData, all_windows, build_dataset
from dpm_ros.data.episodes import Episode, episode_from_drive_log

__all__ = ["DatasetSettings", "all_windows", "Episode", "SplitArrays", "TrainTestData", "build_dataset",
           "episode_from_drive_log"]
