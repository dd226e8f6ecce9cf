"""The DPM's optional physics: combined slip (friction ellipse) and longitudinal load transfer."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from dpm_ros.models import DeepPacejkaModel, ModelConfig, VehicleConstants
from dpm_ros.models.physics import pacejka
from dpm_ros.vehicle.chassis import load_chassis

VEH = VehicleConstants(mass=2000.0, yaw_inertia=4000.0, lf=1.2, lr=1.6, drive_front_share=0.4,
                       brake_front_share=0.7, cg_height=0.7)
TIRE = tuple(torch.tensor([v], dtype=torch.float64) for v in (10.0, 1.3, 0.9, -0.5))


def model(**kw) -> DeepPacejkaModel:
    return DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=VEH, **kw)).double()


def test_options_off_are_the_paper_layer():
    a = torch.tensor([0.05], dtype=torch.float64)
    fx = torch.tensor([5000.0], dtype=torch.float64)
    fy_f, fy_r = model().lateral_forces(a, a, fx, TIRE, TIRE)
    assert float(fy_f) == pytest.approx(float(pacejka(a, *TIRE, VEH.fz_front)))
    assert float(fy_r) == pytest.approx(float(pacejka(a, *TIRE, VEH.fz_rear)))


def test_ellipse_by_hand_drive_and_brake_split():
    a = torch.tensor([0.05, 0.05], dtype=torch.float64)
    fx = torch.tensor([4000.0, -6000.0], dtype=torch.float64)
    fy_f, fy_r = model(combined_slip="ellipse").lateral_forces(a, a, fx, TIRE, TIRE)
    f0, r0 = float(pacejka(a[:1], *TIRE, VEH.fz_front)), float(pacejka(a[:1], *TIRE, VEH.fz_rear))
    for i, (fx_i, share) in enumerate(((4000.0, 0.4), (-6000.0, 0.7))):
        kf = math.sqrt(1 - (fx_i * share / (0.9 * VEH.fz_front)) ** 2)
        kr = math.sqrt(1 - (fx_i * (1 - share) / (0.9 * VEH.fz_rear)) ** 2)
        assert float(fy_f[i]) == pytest.approx(f0 * kf, rel=1e-9)
        assert float(fy_r[i]) == pytest.approx(r0 * kr, rel=1e-9)


def test_ellipse_saturated_axle_keeps_a_finite_gradient():
    a = torch.tensor([0.05], dtype=torch.float64)
    fx = torch.tensor([1e5], dtype=torch.float64, requires_grad=True)     # far beyond the ellipse
    d = torch.tensor([0.9], dtype=torch.float64, requires_grad=True)
    fy_f, fy_r = model(combined_slip="ellipse").lateral_forces(a, a, fx, (TIRE[0], TIRE[1], d, TIRE[3]), TIRE)
    assert 0 < float(fy_f) < 0.02 * float(pacejka(a, *TIRE, VEH.fz_front))
    (fy_f + fy_r).sum().backward()
    assert torch.isfinite(fx.grad).all() and torch.isfinite(d.grad).all()


def test_load_transfer_moves_load_to_the_rear_under_drive():
    a = torch.tensor([0.05], dtype=torch.float64)
    fx = torch.tensor([4000.0], dtype=torch.float64)
    fy_f, fy_r = model(load_transfer=True).lateral_forces(a, a, fx, TIRE, TIRE)
    shift = 4000.0 * 0.7 / 2.8
    assert float(fy_f) == pytest.approx(float(pacejka(a, *TIRE, VEH.fz_front - shift)), rel=1e-9)
    assert float(fy_r) == pytest.approx(float(pacejka(a, *TIRE, VEH.fz_rear + shift)), rel=1e-9)


def test_options_need_their_vehicle_values():
    bare = dataclasses.replace(VEH, drive_front_share=None, cg_height=None)
    for kw in ({"combined_slip": "ellipse"}, {"load_transfer": True}):
        with pytest.raises(ValueError, match="vehicle"):
            DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=bare, **kw))
    with pytest.raises(ValueError, match="combined_slip"):
        ModelConfig(kind="dpm", vehicle=VEH, combined_slip="circle")


def test_vehicle_file_values_reach_the_model_constants():
    full = load_chassis().model_constants()               # the shipped car's file has them
    assert full.cg_height == pytest.approx(0.70) and full.drive_front_share == pytest.approx(0.45)
    assert full.brake_front_share == pytest.approx(0.65)
    from dpm_ros.paths import config_file

    small = load_chassis(config_file("vehicles/example_car.yaml")).model_constants()   # chassis + steering only
    assert small.cg_height is None and small.drive_front_share is None


def test_a_rear_driven_car_has_a_front_drive_share_of_zero():
    rwd = dataclasses.replace(VEH, drive_front_share=0.0, brake_front_share=1.0)
    a = torch.tensor([0.05], dtype=torch.float64)
    fy_f, _ = DeepPacejkaModel(ModelConfig(kind="dpm", vehicle=rwd, combined_slip="ellipse")).double().lateral_forces(
        a, a, torch.tensor([4000.0], dtype=torch.float64), TIRE, TIRE)
    assert float(fy_f) == pytest.approx(float(pacejka(a, *TIRE, VEH.fz_front)))       # the front only steers
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        dataclasses.replace(VEH, drive_front_share=1.5)
