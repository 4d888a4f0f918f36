"""URDF of the sprawling quadruped, generated from the robot config.

Link frames follow the kinematics of :mod:`paperrepro.robot.kinematics` exactly: the body
frame is the reference point of Eq. 3 (and the body's centre of mass); each coxa joint sits
at O_i turned by theta_Zi about z; the femur and tibia joints turn about the leg's y axis at
the ends of L1 and L2, so that a positive angle lowers the link as in Eq. 1; a fixed joint at
the end of L3 carries the foot, a sphere whose centre is the foot point of the kinematics.
Every joint angle zero stretches the leg out horizontally.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

from paperrepro.config import RobotConfig
from paperrepro.io import write_text
from paperrepro.robot.model import JOINT_KINDS, JOINT_NAMES, N_LEGS, RobotModel

ROBOT_NAME = "sprawler"
BODY_LINK = "body"


def foot_link_name(leg: int) -> str:
    """Name of the foot link of 0-based ``leg``."""
    return f"leg{leg + 1}_foot"


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.10g}" for v in values)


def _inertial(parent: ET.Element, mass: float, xyz: tuple[float, float, float], diag) -> None:
    inertial = ET.SubElement(parent, "inertial")
    ET.SubElement(inertial, "origin", xyz=_fmt(*xyz), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_fmt(mass))
    ixx, iyy, izz = diag
    ET.SubElement(
        inertial, "inertia", ixx=_fmt(ixx), ixy="0", ixz="0", iyy=_fmt(iyy), iyz="0", izz=_fmt(izz)
    )


def _geometry(parent: ET.Element, tag: str, shape: str, origin: dict, **attrs: str) -> None:
    elem = ET.SubElement(parent, tag)
    ET.SubElement(elem, "origin", **origin)
    geometry = ET.SubElement(elem, "geometry")
    ET.SubElement(geometry, shape, **attrs)


def _rod_link(robot: ET.Element, name: str, length: float, mass: float, radius: float) -> None:
    """A link that is a cylinder along its own x axis from 0 to ``length`` (m)."""
    link = ET.SubElement(robot, "link", name=name)
    across = mass * radius**2 / 2
    along = mass * (3 * radius**2 + length**2) / 12
    _inertial(link, mass, (length / 2, 0.0, 0.0), (across, along, along))
    origin = {"xyz": _fmt(length / 2, 0, 0), "rpy": _fmt(0, 1.5707963267948966, 0)}
    for tag in ("visual", "collision"):
        _geometry(link, tag, "cylinder", origin, radius=_fmt(radius), length=_fmt(length))


def _joint(robot, name, kind, parent, child, xyz, rpy=(0.0, 0.0, 0.0), axis=None, limits=None):
    joint = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz=_fmt(*xyz), rpy=_fmt(*rpy))
    if axis is not None:
        ET.SubElement(joint, "axis", xyz=_fmt(*axis))
    if limits is not None:
        ET.SubElement(
            joint,
            "limit",
            lower=_fmt(limits.lower),
            upper=_fmt(limits.upper),
            effort=_fmt(limits.effort),
            velocity=_fmt(limits.velocity),
        )
        ET.SubElement(joint, "dynamics", damping="0", friction="0")


def urdf_xml(cfg: RobotConfig) -> str:
    """The robot's URDF as text."""
    model = RobotModel.from_config(cfg)
    robot = ET.Element("robot", name=ROBOT_NAME)

    body = ET.SubElement(robot, "link", name=BODY_LINK)
    sx, sy, sz = cfg.body_size
    m = cfg.body_mass
    _inertial(
        body,
        m,
        (0.0, 0.0, 0.0),
        (m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12),
    )
    for tag in ("visual", "collision"):
        _geometry(body, tag, "box", {"xyz": "0 0 0", "rpy": "0 0 0"}, size=_fmt(sx, sy, sz))

    l1, l2, l3 = cfg.link_lengths
    r_foot = cfg.foot_radius
    for leg in range(N_LEGS):
        names = JOINT_NAMES[3 * leg : 3 * leg + 3]
        links = [f"{n}_link" for n in names]
        hip = model.hips[leg]
        # Coxa about z at the hip, turned to the mounting direction; femur and tibia about y.
        parents = (BODY_LINK, links[0], links[1])
        origins = (tuple(hip), (l1, 0.0, 0.0), (l2, 0.0, 0.0))
        turns = ((0.0, 0.0, float(model.mount_angles[leg])), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        axes = ((0, 0, 1), (0, 1, 0), (0, 1, 0))
        for k in range(3):
            _joint(
                robot,
                names[k],
                "revolute",
                parents[k],
                links[k],
                origins[k],
                rpy=turns[k],
                axis=axes[k],
                limits=cfg.joints[k],
            )
        for link, length, mass in zip(links, cfg.link_lengths, cfg.link_masses, strict=True):
            _rod_link(robot, link, length, mass, cfg.link_radius)
        foot = foot_link_name(leg)
        _joint(robot, f"leg{leg + 1}_ankle", "fixed", links[2], foot, (l3, 0.0, 0.0))
        foot_link = ET.SubElement(robot, "link", name=foot)
        inertia = 2 * cfg.foot_mass * r_foot**2 / 5
        _inertial(foot_link, cfg.foot_mass, (0.0, 0.0, 0.0), (inertia,) * 3)
        centre = {"xyz": "0 0 0", "rpy": "0 0 0"}
        for tag in ("visual", "collision"):
            _geometry(foot_link, tag, "sphere", centre, radius=_fmt(r_foot))
        contact = ET.SubElement(foot_link, "contact")
        ET.SubElement(contact, "lateral_friction", value=_fmt(cfg.lateral_friction))
        ET.SubElement(contact, "spinning_friction", value=_fmt(cfg.spinning_friction))
        ET.SubElement(contact, "rolling_friction", value=_fmt(cfg.rolling_friction))

    ET.indent(robot)
    header = (
        '<?xml version="1.0"?>\n'
        f"<!-- Generated by paperrepro.robot.urdf from the robot config; joint kinds: "
        f"{', '.join(JOINT_KINDS)} -->\n"
    )
    return header + ET.tostring(robot, encoding="unicode") + "\n"


def write_urdf(cfg: RobotConfig, path: str | os.PathLike[str]) -> None:
    """Write the URDF to ``path`` atomically."""
    write_text(path, urdf_xml(cfg))
