"""Controller settings: one flat name → value table shared by the node and the in-process runs.

``config/smppi_controller.yaml`` holds them under ``smppi_controller.ros__parameters`` (the node's
parameter file); :func:`load_controller_settings` reads the same file for in-process experiments,
so both run with identical numbers.  :func:`build_controller` turns them into a
:class:`~dpm_ros.mppi.controller.DrivingController`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from dpm_ros.mppi.config import SMPPIConfig
from dpm_ros.mppi.risk import RiskSpeedLaw

_S = SMPPIConfig()
_R = RiskSpeedLaw()

# name: (default, description, unit)
DEFAULTS: dict[str, tuple[Any, str, str]] = {
    "model": ("dpm", "dynamics model: 'dpm' / 'ffnn' (shipped) or a model file path", ""),
    "risk_aware": (False, "DPM-R: v_ref from ΔCα (estimator/cornering_stiffness); false: fixed v_ref", ""),
    "v_ref": (_R.v_max, "fixed reference speed (risk off); v_max of the risk law", "m/s"),
    "risk_v_min": (_R.v_min, "lowest v_ref of the risk law", "m/s"),
    "risk_w1": (_R.w1, "w1 of v_ref = v_max − w1·log(w2·ΔCα + w3)", "m/s"),
    "risk_w2": (_R.w2, "w2 of the risk law", "rad/N"),
    "risk_w3": (_R.w3, "w3 of the risk law", ""),
    "risk_floor": (_R.floor, "DPM-R noise floor: ΔCα below it counts as no risk (0 = off, the paper's law)", "N/rad"),
    "risk_v_ref_rise": (0.2, "DPM-R: v_ref climbs back at most this fast (falls at once)", "m/s²"),
    "fallback_decel": (3.0, "non-finite odometry, or none for odom_timeout (timer): steering held, v_des falls "
                       "this fast (the safe stop through the PI)", "m/s²"),
    "track": ("circle", "track of the cost map (config/tracks name or YAML path)", ""),
    "samples": (1024, "K: sampled sequences per iteration", ""),
    "samples_min": (256, "realtime (trigger timer): fewest samples the deadline keeping may plan with "
                    "(K halves from samples down to it when a plan would overrun; >= samples: off)", ""),
    "cycle_budget": (0.0, "realtime: the plans' time budget (K steps down above 0.8 of it); 0 = the loop's deadline "
                     "(0.8 of the period)", "s"),
    "horizon": (_S.horizon, "T: steps of dt", ""),
    "temperature": (_S.temperature, "λ of the path-integral weights", ""),
    "noise_steer_rate": (_S.noise_std[0], "std of the sampled steering rate", "rad/s"),
    "noise_accel": (_S.noise_std[1], "std of the sampled v_des rate", "m/s²"),
    "smooth_steer_rate": (_S.smoothness[0], "weight of δ̇² per step", ""),
    "smooth_accel": (_S.smoothness[1], "weight of v̇_des² per step", ""),
    "vehicle": ("", "vehicle YAML whose steering limits bound δ and δ̇ ('' = config/vehicle.yaml)", ""),
    "steer_limit": (math.nan, "|δ| bound; NaN = steer_lock_share × the vehicle YAML's steering.max_angle", "rad"),
    "steer_lock_share": (0.8, "share of the full steering lock the plan may use when steer_limit is NaN", ""),
    "steer_rate_limit": (math.nan, "|δ̇| bound; NaN = the vehicle YAML's steering.max_rate", "rad/s"),
    "accel_limit": (_S.accel_limit, "|v̇_des| bound", "m/s²"),
    "speed_max": (_S.speed_max, "v_des upper bound", "m/s"),
    "weight_track": (10000.0, "weight of the cost map M (outside the track)", ""),
    "track_absorbing": (True, "a rollout that left the track counts as outside for the rest of its horizon", ""),
    "track_margin": (0.0, "keep-out band inside each track edge that the cost map counts as outside", "m"),
    "weight_circle": (1.0, "weight of (√(px²+py²) − R)² (circle track only)", ""),
    "weight_slip": (1.0, "weight of the slip cost", ""),
    "slip_threshold": (0.1, "α_th of the slip cost's hard part", "rad"),
    "weight_speed": (1.0, "weight of (vx − v_ref)²", ""),
    "seed": (_S.seed, "seed of the sampling noise", ""),
    "threads": (1, "torch intra-op threads (0: torch default)", ""),
    "compile": (True, "torch.compile the model step at start-up (≈5× faster; falls back to eager if it fails)", ""),
    "rollout": ("torch", "how the samples are rolled out: 'torch' (the model step by step, CPU or CUDA) or 'fast' "
                "(the blocked CPU kernel of dpm_ros.mppi.fast_rollout; falls back to torch with one WARN)", ""),
}


def load_controller_settings(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Defaults ← the YAML's ``smppi_controller.ros__parameters`` ← ``overrides``; unknown names refused."""
    values = {k: v[0] for k, v in DEFAULTS.items()}
    if path is None:
        from dpm_ros.paths import config_file

        path = config_file("smppi_controller.yaml")
    doc = yaml.safe_load(Path(path).read_text()) or {}
    params = dict((doc.get("smppi_controller") or {}).get("ros__parameters") or {})
    params.pop("use_sim_time", None)
    for src in (params, overrides or {}):
        unknown = set(src) - set(values) - NODE_ONLY
        if unknown:
            raise ValueError(f"unknown controller settings {sorted(unknown)}")
        values.update({k: v for k, v in src.items() if k in values})
    return values


# parameters only the ROS node has (waiting, publishing); ignored in-process
NODE_ONLY = {"wait_for_risk", "risk_timeout", "risk_hold", "risk_first_wait", "publish_rollouts", "publish_track", "trigger", "odom_timeout", "interface",
             "stamp_window"}


def steering_limits(v: dict[str, Any]) -> tuple[float, float]:
    """(|δ| bound, |δ̇| bound): the parameters, or where NaN from the vehicle YAML's steering limits.

    The δ bound from the vehicle is ``steer_lock_share`` of its full lock: a learned model has the
    least data at full lock (in the shipped training set 0.1 % of the samples at μ ≤ 0.5 and
    6–9 m/s have |δ| ≥ 0.49 rad), and a plan that leans on the model there trusts its guess of a
    saturated front axle (results/circular notes: the car spiralled in at full lock).
    """
    limit, rate = float(v["steer_limit"]), float(v["steer_rate_limit"])
    if math.isnan(limit) or math.isnan(rate):
        from dpm_ros.vehicle.chassis import load_chassis

        car = load_chassis(v.get("vehicle") or None)
        share = float(v["steer_lock_share"])
        if not (0.0 < share <= 1.0):
            raise ValueError(f"steer_lock_share must be in (0, 1], got {share!r}")
        limit = share * car.max_steer if math.isnan(limit) else limit
        rate = car.max_steer_rate if math.isnan(rate) else rate
    return limit, rate


def smppi_config(v: dict[str, Any], device: str = "cpu") -> SMPPIConfig:
    steer_limit, steer_rate_limit = steering_limits(v)
    return SMPPIConfig(samples=int(v["samples"]), horizon=int(v["horizon"]), temperature=float(v["temperature"]),
                       noise_std=(float(v["noise_steer_rate"]), float(v["noise_accel"])),
                       smoothness=(float(v["smooth_steer_rate"]), float(v["smooth_accel"])),
                       steer_limit=steer_limit, steer_rate_limit=steer_rate_limit,
                       accel_limit=float(v["accel_limit"]), speed_max=float(v["speed_max"]), seed=int(v["seed"]),
                       threads=int(v["threads"]), device=device, rollout=str(v.get("rollout", "torch")))


def anytime_policy(v: dict[str, Any], deadline_s: float):
    """The realtime deadline keeping (:class:`dpm_ros.mppi.anytime.AnytimePolicy`) from settings ``v``;
    ``deadline_s``: the realtime loop's deadline after a tick, the budget when ``cycle_budget`` is 0."""
    from dpm_ros.mppi.anytime import AnytimePolicy

    budget = float(v["cycle_budget"])
    if not (math.isfinite(budget) and budget >= 0):
        raise ValueError(f"cycle_budget must be >= 0 s, got {budget!r}")
    k, k_min = int(v["samples"]), int(v["samples_min"])
    if k_min < 1:
        raise ValueError(f"samples_min must be >= 1, got {k_min}")
    # samples_min above samples (a small K set for a run): no lower rung, the policy keeps K = samples
    return AnytimePolicy(k, min(k_min, k), budget or float(deadline_s))


def risk_law(v: dict[str, Any]) -> RiskSpeedLaw:
    return RiskSpeedLaw(v_max=float(v["v_ref"]), v_min=float(v["risk_v_min"]), w1=float(v["risk_w1"]),
                        w2=float(v["risk_w2"]), w3=float(v["risk_w3"]), floor=float(v["risk_floor"]))


def build_costs(v: dict[str, Any], track, device: str = "cpu", cost_map=None):
    """The critics from settings ``v``; ``cost_map`` reuses one already built for ``track`` and
    ``track_margin`` (both read-only in the node, so a run-time change never needs a new one)."""
    from dpm_ros.mppi.costs import default_costs

    costs = default_costs(track, device=device, slip_threshold=float(v["slip_threshold"]),
                          edge_margin=float(v["track_margin"]), absorbing=bool(v["track_absorbing"]),
                          cost_map=cost_map)
    for name, key in (("track", "weight_track"), ("circle", "weight_circle"), ("slip", "weight_slip"),
                      ("speed", "weight_speed")):
        try:
            costs.by_name(name).weight = float(v[key])
        except KeyError:
            pass
    return costs


def build_controller(v: dict[str, Any], track, model=None, device: str = "cpu", compile_now: bool = True):
    """A :class:`DrivingController` from settings ``v`` (``model`` given: skip loading it).

    With ``compile`` set and ``compile_now`` False the caller runs ``enable_compile()`` itself
    (the node does it in a worker thread, so it answers SIGINT while compiling).
    """
    from dpm_ros.models.defaults import resolve_model
    from dpm_ros.mppi.controller import DrivingController

    if model is None:
        model, _, _ = resolve_model(str(v["model"]), device)
    ctl = DrivingController(model, build_costs(v, track, device), smppi_config(v, device),
                            risk_law(v) if v["risk_aware"] else None, v_ref=float(v["v_ref"]),
                            v_ref_rise=float(v["risk_v_ref_rise"]), fallback_decel=float(v["fallback_decel"]))
    if v["compile"] and compile_now:
        ctl.enable_compile()
    return ctl
