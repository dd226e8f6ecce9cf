"""Estimation experiments (no ROS): metrics, multi-step rollouts, latent-force checks, plots, report."""
