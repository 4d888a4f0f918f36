"""The crawl gait: leg order, phase timing and swing-foot trajectories.

One iteration (leg step) is ``paper.SAMPLES_PER_ITERATION`` control samples: first a four-leg
shift of ``shift`` samples, in which the COM moves into the next support triangle, then the
swing of one leg over the rest. Four iterations, one per leg, make a cycle. The nominal
stance puts each foot ``L1 + foot_reach`` from its hip along the mounting direction, on the
ground, with the hips ``hip_height`` up; a cycle moves every foot by the cycle's stride, so
each cycle ends in the nominal stance around the new stance centre.
"""

from __future__ import annotations

import numpy as np


def crawl_order(direction: np.ndarray, hips_xy: np.ndarray) -> tuple[int, ...]:
    """Leg order (0-based) of one cycle walking along ``direction``: the lateral sequence.

    Rear leg of the left side, front leg of the left side, then rear and front of the
    right side, "left", "rear" and "front" taken relative to the walking direction. Each
    swing then leaves a support triangle on the side of the leg that swung last.
    """
    d = np.asarray(direction, dtype=float)
    norm = float(np.hypot(*d))
    if not norm > 0:
        raise ValueError(f"direction={d.tolist()}: expected a non-zero (x, y) vector")
    d = d / norm
    left = np.array([-d[1], d[0]])
    side = hips_xy @ left
    along = hips_xy @ d
    by_side = np.argsort(-side, kind="stable")
    order: list[int] = []
    for pair in (by_side[:2], by_side[2:]):
        order.extend(sorted(pair.tolist(), key=lambda leg: along[leg]))
    return tuple(order)


def smoothstep(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 10 t^3 - 15 t^4 + 6 t^5 on [0, 1] (zero rate and curvature at ends)."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 + tau * (-15 + 6 * tau))


def swing_trajectory(
    lift_off: np.ndarray, touch_down: np.ndarray, samples: int, height: float
) -> np.ndarray:
    """Foot centre ``(samples, 3)`` at the end of each control sample of one swing (m).

    Horizontal motion follows :func:`smoothstep`, so the foot leaves and reaches its
    footholds with zero speed; the foot rises by ``height`` along ``sin^2(pi t)`` above the
    straight line between the footholds: zero vertical speed at both ends, but a quick
    (quadratic) lift-off and touch-down, so that the swing foot is unloaded from the first
    samples on rather than dragged.
    """
    tau = np.arange(1, samples + 1) / samples
    s = smoothstep(tau)[:, None]
    path = lift_off + s * (touch_down - lift_off)
    path[:, 2] += height * np.sin(np.pi * tau) ** 2
    return path
