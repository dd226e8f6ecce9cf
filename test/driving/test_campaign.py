"""The campaign plans: 70 minutes over 4 maneuvers × 7 friction levels, and the validation drive."""

from __future__ import annotations

import numpy as np
import pytest

from dpm_ros.driving import (
    MANEUVERS,
    MU_LEVELS,
    V_MAX,
    VALIDATION_CORNER_MU,
    plan_summary,
    training_campaign,
    validation_campaign,
)


def test_default_plan_totals_70_minutes_over_every_cell():
    plan = training_campaign()
    assert sum(ep.ticks for ep in plan) == 70 * 600  # 0.1 s ticks
    assert plan_summary(plan)["total"] == 4200.0
    assert MU_LEVELS == (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    cells = {}
    for ep in plan:
        cells[(ep.maneuver, ep.mu)] = cells.get((ep.maneuver, ep.mu), 0) + ep.ticks
        assert 30.0 <= ep.duration <= 90.0
        assert ep.track == ("six_corner" if ep.maneuver in ("zigzag", "high_speed") else "flat_ground")
        assert ep.corner_mu is None and ep.v_max == V_MAX
    assert set(cells) == {(m, mu) for m in MANEUVERS for mu in MU_LEVELS}  # 4 types × 7 μ
    assert set(cells.values()) == {1500}  # 150 s each
    assert [ep.index for ep in plan] == list(range(len(plan)))
    assert len({ep.seed for ep in plan}) == len(plan)
    assert len({ep.name for ep in plan}) == len(plan)


@pytest.mark.parametrize("minutes", [1.0, 10.0, 33.3, 70.0, 125.0])
def test_any_length_totals_exactly(minutes):
    plan = training_campaign(minutes=minutes, max_episode=60.0)
    assert sum(ep.ticks for ep in plan) == round(minutes * 600)
    assert all(0 < ep.ticks <= 600 for ep in plan)
    per_cell = {}
    for ep in plan:
        per_cell[(ep.maneuver, ep.mu)] = per_cell.get((ep.maneuver, ep.mu), 0) + ep.ticks
    assert len(per_cell) == 28 and max(per_cell.values()) - min(per_cell.values()) <= 1


def test_plan_is_deterministic_and_seeded():
    assert training_campaign(seed=3) == training_campaign(seed=3)
    a = [ep.seed for ep in training_campaign(seed=3)]
    b = [ep.seed for ep in training_campaign(seed=4)]
    assert a != b


def test_plan_refuses_impossible_requests():
    for kwargs in ({"minutes": 0.0}, {"minutes": float("nan")}, {"maneuvers": ["drift"]}, {"maneuvers": []},
                   {"mu_levels": []}, {"mu_levels": [0.0]}, {"minutes": 0.001}, {"max_episode": 0.0}):
        with pytest.raises(ValueError):
            training_campaign(**kwargs)
    with pytest.raises(ValueError):
        validation_campaign(maneuvers=["slide"])


def test_validation_plan_is_the_papers_track():
    plan = validation_campaign()
    assert sum(ep.ticks for ep in plan) == 4 * 600
    assert {ep.maneuver for ep in plan} == {"high_speed", "zigzag"}
    assert all(ep.track == "six_corner" and ep.mu is None for ep in plan)
    assert all(ep.corner_mu == VALIDATION_CORNER_MU == (0.45, 0.55, 0.65, 0.75, 0.85, 0.95) for ep in plan)
    track = plan[0].load_track()
    assert track.default_mu == 1.0
    mid = [float(np.mean(r)) for r in track.corner_ranges]  # arc length in the middle of each corner
    xy = [track.pose_at(s)[:2] for s in mid]
    assert [float(track.friction(x, y)) for x, y in xy] == list(VALIDATION_CORNER_MU)
    assert plan_summary(plan)["validation"] == 240.0


def test_episode_track_carries_its_friction():
    ep = next(ep for ep in training_campaign() if ep.maneuver == "slide" and ep.mu == 0.6)
    track = ep.load_track()
    assert track.name == "flat_ground" and float(track.friction(10.0, -5.0)) == 0.6


def test_external_plan_names_by_surface_and_summarizes_without_mu():
    """External episodes have μ None (the user's road): plan_summary once raised TypeError on them."""
    from dpm_ros.driving.campaign import external_campaign

    plan = external_campaign(minutes=1.0, seed=0, surface="wet")
    assert [ep.name for ep in plan] == ["000_slide_wet", "001_random_wet"]
    assert plan_summary(plan)["surface=wet"] == 60.0 and plan_summary(plan)["total"] == 60.0
    assert external_campaign(minutes=1.0)[0].name == "000_slide_ext"
    with pytest.raises(ValueError, match="surface"):
        external_campaign(minutes=1.0, surface="a b")
