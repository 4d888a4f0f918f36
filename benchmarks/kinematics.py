"""FK plus IK of one walking cycle (240 time steps x 4 legs): vectorised against a loop.

The baseline is the same math (Eq. 1-3 and Eq. 5-8 in the leg's base frame) written per
sample and per leg in plain Python, as one would transcribe the paper. Both run here, on the
same inputs, and must agree before they are timed. Last stdout line: JSON with the medians.
"""

from __future__ import annotations

import json
import math
import statistics
import time

import numpy as np

from paperrepro.config import compose
from paperrepro.robot import kinematics as K
from paperrepro.robot.model import RobotModel

STEPS, REPEATS = 240, 31


def _rot(roll: float, pitch: float, yaw: float) -> list[list[float]]:
    cr, cp, cy = math.cos(roll), math.cos(pitch), math.cos(yaw)
    sr, sp, sy = math.sin(roll), math.sin(pitch), math.sin(yaw)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def loop_ik_fk(model: RobotModel, feet: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """IK then FK, one sample and one leg at a time; returns the FK feet (T, 4, 3)."""
    l1, l2, l3 = (float(v) for v in model.link_lengths)
    out = np.empty_like(feet)
    for t in range(feet.shape[0]):
        x, y, z, roll, pitch, yaw = (float(v) for v in pose[t])
        r = _rot(roll, pitch, yaw)
        for leg in range(4):
            hx, hy, hz = (float(v) for v in model.hips[leg])
            cm, sm = math.cos(model.mount_angles[leg]), math.sin(model.mount_angles[leg])
            d = [float(feet[t, leg, i]) - c for i, c in enumerate((x, y, z))]
            b = [sum(r[j][i] * d[j] for j in range(3)) for i in range(3)]
            b = [b[0] - hx, b[1] - hy, b[2] - hz]
            lx, ly, lz = cm * b[0] + sm * b[1], cm * b[1] - sm * b[0], b[2]
            theta1 = math.atan2(ly, lx)
            radial, drop = math.hypot(lx, ly) - l1, -lz
            dist = math.hypot(radial, drop)
            cos_knee = max(-1.0, min(1.0, (l2 * l2 + l3 * l3 - dist * dist) / (2 * l2 * l3)))
            knee = math.acos(cos_knee)
            theta3 = math.pi - knee
            theta2 = math.atan2(drop, radial) - math.atan2(l3 * math.sin(knee), l2 - l3 * cos_knee)
            # FK of the solution (Eq. 1, Eq. 2, Eq. 3).
            rad = l1 + l2 * math.cos(theta2) + l3 * math.cos(theta2 + theta3)
            px, py = rad * math.cos(theta1), rad * math.sin(theta1)
            pz = -l2 * math.sin(theta2) - l3 * math.sin(theta2 + theta3)
            bx, by, bz = cm * px - sm * py + hx, sm * px + cm * py + hy, pz + hz
            for i, c in enumerate((x, y, z)):
                out[t, leg, i] = r[i][0] * bx + r[i][1] * by + r[i][2] * bz + c
    return out


def vector_ik_fk(model: RobotModel, feet: np.ndarray, pose: np.ndarray) -> np.ndarray:
    return K.forward(model, K.inverse(model, feet, pose), pose)


def cycle_inputs(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """A cycle-like body motion (travel, sway, tilt) over fixed stance feet."""
    s = np.linspace(0.0, 1.0, STEPS)
    pose = np.zeros((STEPS, 6))
    pose[:, 0] = 0.10 * s
    pose[:, 1] = 0.02 * np.sin(2 * np.pi * 2 * s)
    pose[:, 2] = 0.135
    pose[:, 3] = 0.03 * np.sin(2 * np.pi * 4 * s)
    pose[:, 4] = 0.02 * np.cos(2 * np.pi * 4 * s)
    direction = np.column_stack(
        [np.cos(model.mount_angles), np.sin(model.mount_angles), np.zeros(4)]
    )
    feet = model.hips + (model.link_lengths[0] + 0.17) * direction + [0.05, 0.0, 0.0]
    feet[:, 2] = 0.015
    return np.broadcast_to(feet, (STEPS, 4, 3)).copy(), pose


def median_seconds(fn, *args) -> float:
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    model = RobotModel.from_config(compose().robot)
    feet, pose = cycle_inputs(model)
    np.testing.assert_allclose(vector_ik_fk(model, feet, pose), feet, atol=1e-12)
    np.testing.assert_allclose(loop_ik_fk(model, feet, pose), feet, atol=1e-12)
    vec = median_seconds(vector_ik_fk, model, feet, pose)
    loop = median_seconds(loop_ik_fk, model, feet, pose)
    print(
        f"FK+IK of {STEPS} steps x 4 legs: vectorised {vec * 1e3:.3f} ms, "
        f"per-sample loop {loop * 1e3:.3f} ms (medians of {REPEATS})"
    )
    result = {
        "benchmark": "kinematics",
        "steps": STEPS,
        "legs": 4,
        "repeats": REPEATS,
        "fk_ik_ms_median": round(vec * 1e3, 4),
        "baseline_ms_median": round(loop * 1e3, 4),
        "ratio": round(loop / vec, 2),
        "goal_ms": 1.0,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
