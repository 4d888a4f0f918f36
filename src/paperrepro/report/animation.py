"""An animation of one recorded walk, rendered headless by PyBullet's software renderer.

The walk is replayed, not re-simulated: each frame puts the robot at the recorded base pose
and measured joint angles (:mod:`paperrepro.sim.records`) in a world with the same plane, and
renders it with ``ER_TINY_RENDERER`` (no display, no GPU). The camera follows the body.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pybullet_data

from paperrepro.io import atomic_write
from paperrepro.robot.model import JOINT_NAMES
from paperrepro.sim.records import WalkRecord
from paperrepro.sim.world import pb


def frame_indices(samples: int, control_rate_hz: float, fps: int) -> np.ndarray:
    """The control samples shown at ``fps`` frames per second (the first and last kept)."""
    if samples <= 0:
        raise ValueError(f"a walk of {samples} samples: expected at least one to animate")
    step = max(1, round(control_rate_hz / fps))
    idx = np.arange(0, samples, step)
    return idx if idx[-1] == samples - 1 else np.r_[idx, samples - 1]


def render_frames(
    urdf: str | os.PathLike[str],
    record: WalkRecord,
    control_rate_hz: float,
    fps: int,
    width: int,
    height: int,
) -> list[np.ndarray]:
    """RGB frames ``(height, width, 3)`` uint8 of the recorded walk."""
    client = pb.connect(pb.DIRECT)
    try:
        pb.loadURDF(os.path.join(pybullet_data.getDataPath(), "plane.urdf"), physicsClientId=client)
        robot = pb.loadURDF(str(urdf), physicsClientId=client)
        by_name = {
            pb.getJointInfo(robot, j, physicsClientId=client)[1].decode(): j
            for j in range(pb.getNumJoints(robot, physicsClientId=client))
        }
        joints = [by_name[name] for name in JOINT_NAMES]
        projection = pb.computeProjectionMatrixFOV(
            fov=45.0, aspect=width / height, nearVal=0.05, farVal=10.0
        )
        frames = []
        for i in frame_indices(len(record.t_s), control_rate_hz, fps):
            pose = record.base_pose[i]
            quat = pb.getQuaternionFromEuler(pose[3:].tolist())
            pb.resetBasePositionAndOrientation(
                robot, pose[:3].tolist(), quat, physicsClientId=client
            )
            for index, angle in zip(joints, record.measured[i].tolist(), strict=True):
                pb.resetJointState(robot, index, angle, physicsClientId=client)
            view = pb.computeViewMatrixFromYawPitchRoll(
                cameraTargetPosition=[pose[0], pose[1], 0.05],
                distance=1.1,
                yaw=35.0,
                pitch=-30.0,
                roll=0.0,
                upAxisIndex=2,
            )
            _, _, rgba, _, _ = pb.getCameraImage(
                width,
                height,
                view,
                projection,
                renderer=pb.ER_TINY_RENDERER,
                physicsClientId=client,
            )
            frames.append(np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3])
        return frames
    finally:
        pb.disconnect(physicsClientId=client)


def save_gif(frames: list[np.ndarray], fps: int, path: str | os.PathLike[str]) -> None:
    """Write ``frames`` as a looping GIF at ``fps``, atomically."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to write: expected at least one")
    images = [Image.fromarray(f) for f in frames]
    with atomic_write(Path(path), "wb") as handle:
        images[0].save(
            handle,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=round(1000 / fps),
            loop=0,
        )


def walk_gif(
    urdf: str | os.PathLike[str],
    record: WalkRecord,
    control_rate_hz: float,
    path: str | os.PathLike[str],
    fps: int = 10,
    width: int = 480,
    height: int = 320,
) -> int:
    """Render ``record`` and write it to ``path``; returns the number of frames."""
    frames = render_frames(urdf, record, control_rate_hz, fps, width, height)
    save_gif(frames, fps, path)
    return len(frames)
