"""The robot's geometry as arrays, built once from :class:`paperrepro.config.RobotConfig`.

Joint index j = 3 (leg - 1) + (k - 1) for leg 1..4 and joint k 1..3 (j1 coxa about the body
z axis, j2 femur and j3 tibia about the leg's horizontal axis). Arrays here are 0-based:
``leg`` 0..3 is the paper's leg 1..4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from paperrepro.config import RobotConfig

N_LEGS = 4
JOINTS_PER_LEG = 3
N_JOINTS = N_LEGS * JOINTS_PER_LEG
JOINT_KINDS = ("coxa", "femur", "tibia")
JOINT_NAMES = tuple(
    f"leg{leg + 1}_{kind}" for leg in range(N_LEGS) for kind in JOINT_KINDS
)  # the URDF's joint names, in joint-index order


def joint_index(leg: int, k: int) -> int:
    """Joint index of the paper's leg ``leg`` (1..4) and joint ``k`` (1..3)."""
    if not (1 <= leg <= N_LEGS and 1 <= k <= JOINTS_PER_LEG):
        raise ValueError(f"leg={leg}, k={k}: expected leg in 1..4 and k in 1..3")
    return JOINTS_PER_LEG * (leg - 1) + (k - 1)


@dataclass(frozen=True, eq=False)
class RobotModel:
    """Kinematic constants: hip mounts, link lengths and joint limits (m, rad)."""

    hips: np.ndarray  # (4, 3) O_i in the body frame
    mount_angles: np.ndarray  # (4,) theta_Zi as used
    link_lengths: np.ndarray  # (3,) L1, L2, L3
    lower: np.ndarray  # (12,) joint lower limits
    upper: np.ndarray  # (12,) joint upper limits
    body_mass: float  # kg, centred on the body-frame origin
    link_masses: np.ndarray  # (3,) coxa, femur, tibia (kg), each centred on its link
    foot_mass: float  # kg, at the foot point

    @property
    def leg_mass(self) -> float:
        """One leg's links and foot (kg)."""
        return float(self.link_masses.sum()) + self.foot_mass

    @property
    def total_mass(self) -> float:
        return self.body_mass + N_LEGS * self.leg_mass

    @property
    def reach(self) -> tuple[float, float]:
        """Smallest and largest distance from the femur joint to the foot (m)."""
        _, l2, l3 = self.link_lengths
        return abs(l2 - l3), l2 + l3

    @classmethod
    def from_config(cls, cfg: RobotConfig) -> RobotModel:
        hips = np.array([[h.x, h.y, 0.0] for h in cfg.hips])
        if cfg.mounting == "radial":
            angles = np.arctan2(hips[:, 1], hips[:, 0])
        else:
            angles = np.radians([h.theta_z_deg for h in cfg.hips])
        lower = np.tile([j.lower for j in cfg.joints], N_LEGS)
        upper = np.tile([j.upper for j in cfg.joints], N_LEGS)
        masses = np.array(cfg.link_masses, dtype=float)
        arrays = (hips, angles, np.array(cfg.link_lengths, dtype=float), lower, upper, masses)
        for a in arrays:
            a.setflags(write=False)
        return cls(*arrays[:5], cfg.body_mass, masses, cfg.foot_mass)


def mounting_degrees(cfg: RobotConfig) -> list[float]:
    """theta_Zi (deg) of each leg under the configured reading, for docs and reports."""
    return [math.degrees(a) for a in RobotModel.from_config(cfg).mount_angles]
