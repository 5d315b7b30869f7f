"""The replay's verdict and its ``replay.json`` document.

Passed: the object was not dropped, and the worst (hence also the final) position and
rotation errors over the steps are within the thresholds of the settings. Slip and
MuJoCo's normal forces are reported, not judged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from reconfig.replay.replay import HOLDING_MODES, ReplayResult
from reconfig.replay.replay_settings import ReplaySettings

FORMAT = "reconfig-replay/1"

CONTROLLER = (
    "fingertip spheres on free joints, weight compensated, pushed with the planned force "
    "(normal part times squeeze_scale) plus stiff position tracking across the planned "
    "normal and a weak spring along it (force control), orientation tracking the planned "
    "rolling; arm links are not simulated"
)


@dataclass(frozen=True)
class Verdict:
    passed: bool
    reasons: tuple[str, ...]
    """Why it failed: which step, which error (empty when passed)."""


def _worst(values: np.ndarray) -> tuple[float, int | None]:
    if np.all(np.isnan(values)):
        return math.nan, None
    k = int(np.nanargmax(values))
    return float(values[k]), k


def _last_measured(values: np.ndarray) -> tuple[float, int | None]:
    measured = np.flatnonzero(~np.isnan(values))
    if not len(measured):
        return math.nan, None
    return float(values[measured[-1]]), int(measured[-1])


def verdict(result: ReplayResult, settings: ReplaySettings) -> Verdict:
    """The verdict on ``result`` with ``settings``' thresholds."""
    reasons = []
    if result.dropped:
        reasons.append(f"dropped at step {result.dropped_at}: {result.drop_reason}")
    for name, values, limit, unit in (
        ("position", result.position_error, settings.max_position_error, "m"),
        ("rotation", result.rotation_error, settings.max_rotation_error, "rad"),
    ):
        worst, k = _worst(values)
        if k is not None and worst > limit:
            reasons.append(f"{name} error {worst:.3g} {unit} at step {k} over {limit:g} {unit}")
    return Verdict(not reasons, tuple(reasons))


def _number(x) -> float | None:
    x = float(x)
    return None if math.isnan(x) or math.isinf(x) else x


def replay_document(
    result: ReplayResult,
    settings: ReplaySettings,
    agents: list[str],
    plan_path: str = "",
    scene_path: str = "",
    scene_name: str = "",
    dimension: int | None = None,
) -> dict:
    """The ``replay.json`` document (JSON-ready; NaN written as null)."""
    judged = verdict(result, settings)
    steps = []
    for k in range(len(result.position_error)):
        contacts = []
        for i, agent in enumerate(agents):
            mode = result.plan.modes[k - 1][i] if k > 0 else None
            contacts.append(
                {
                    "agent": agent,
                    "mode_into_step": mode,
                    "in_contact": bool(result.in_contact[k, i]),
                    "normal_force": _number(result.normal_force[k, i]),
                    "planned_normal_force": _number(result.planned_normal_force[k, i]),
                    "contact_offset": _number(result.contact_offset[k, i]),
                    "slip": _number(result.slip[k, i]),
                }
            )
        steps.append(
            {
                "step": k,
                "measured": not math.isnan(result.position_error[k]),
                "position_error": _number(result.position_error[k]),
                "rotation_error": _number(result.rotation_error[k]),
                "contacts": contacts,
            }
        )
    worst_position, position_step = _worst(result.position_error)
    worst_rotation, rotation_step = _worst(result.rotation_error)
    worst_slip, slip_at = math.nan, None
    if not np.all(np.isnan(result.slip)):
        index = np.unravel_index(int(np.nanargmax(result.slip)), result.slip.shape)
        worst_slip, slip_at = float(result.slip[index]), (int(index[0]), agents[index[1]])
    final_position, final_step = _last_measured(result.position_error)
    final_rotation, _ = _last_measured(result.rotation_error)
    return {
        "format": FORMAT,
        "plan": plan_path,
        "scene": scene_path,
        "scene_name": scene_name,
        "dimension": dimension,
        "mujoco_version": mujoco.__version__,
        "verdict": "ok" if judged.passed else "fail",
        "reasons": list(judged.reasons),
        "thresholds": {
            "max_position_error": settings.max_position_error,
            "max_rotation_error": settings.max_rotation_error,
        },
        "dropped": result.dropped,
        "dropped_at": result.dropped_at,
        "drop_reason": result.drop_reason,
        "worst": {
            "position_error": _number(worst_position),
            "position_step": position_step,
            "rotation_error": _number(worst_rotation),
            "rotation_step": rotation_step,
            "slip": _number(worst_slip),
            "slip_step": None if slip_at is None else slip_at[0],
            "slip_agent": None if slip_at is None else slip_at[1],
            "slip_modes": list(HOLDING_MODES),
        },
        "final": {
            "step": final_step,
            "position_error": _number(final_position),
            "rotation_error": _number(final_rotation),
        },
        "settings": settings.as_dict(),
        "fingertip_mu": dict(zip(agents, result.mu, strict=True)),
        "model": {"object": result.description, "fingertips": CONTROLLER},
        "simulated_time_s": result.simulated_time,
        "wall_time_s": result.wall_time,
        "units": {"position_error": "m", "rotation_error": "rad", "slip": "m", "force": "N"},
        "steps": steps,
    }


def summary_line(document: dict) -> str:
    """One line: verdict, worst and final errors, steps."""
    worst, final = document["worst"], document["final"]

    def mm(x):
        return "-" if x is None else f"{1e3 * x:.3g} mm"

    def rad(x):
        return "-" if x is None else f"{x:.3g} rad"

    head = "replay OK" if document["verdict"] == "ok" else "replay FAIL"
    line = (
        f"{head}: {len(document['steps'])} steps, worst position error "
        f"{mm(worst['position_error'])} (step {worst['position_step']}), rotation "
        f"{rad(worst['rotation_error'])} (step {worst['rotation_step']}); final "
        f"{mm(final['position_error'])}, {rad(final['rotation_error'])}; "
        f"{document['wall_time_s']:.1f} s"
    )
    if document["reasons"]:
        line += " -- " + "; ".join(document["reasons"])
    return line
