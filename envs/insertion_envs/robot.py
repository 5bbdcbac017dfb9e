"""The KUKA LBR iiwa 14 R820, as described by pybullet_data's ``kuka_iiwa/model.urdf``.

That URDF (BSD, from the rtkg/lbr_iiwa xacro) has the iiwa 14's kinematics (0.36 / 0.42 /
0.40 / 0.126 m between the joint axes) and simplified link masses. Both engines load the
same file, so the robot is identical across backends.
"""

import os
import xml.etree.ElementTree as ET

import numpy as np

from .errors import ConfigError

JOINT_NAMES = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
LINK_NAMES = [f"lbr_iiwa_link_{i}" for i in range(0, 8)]
FLANGE_LINK = "lbr_iiwa_link_7"
# The media flange face lies 0.045 m beyond link 7's origin along its z axis.
FLANGE_OFFSET_M = 0.045
# KUKA's published maximum joint torques for the LBR iiwa 14 R820 (N m).
TORQUE_LIMITS = np.array([320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0])
# A posture with the flange pointing down in front of the robot; IK starts here and the
# null-space controller holds the elbow near the reset solution.
HOME_Q = np.array([0.0, 0.6, 0.0, -1.4, 0.0, 1.15, 0.0])
JOINT_LIMITS = np.array(
    [[-2.967, 2.967], [-2.094, 2.094], [-2.967, 2.967], [-2.094, 2.094],
     [-2.967, 2.967], [-2.094, 2.094], [-3.054, 3.054]]
)


def urdf_path():
    try:
        import pybullet_data
    except ImportError as exc:  # pragma: no cover - the harness installs it
        raise ImportError(
            "pybullet_data (from the pybullet package) provides the iiwa URDF; "
            "install envs/requirements.txt"
        ) from exc
    return os.path.join(pybullet_data.getDataPath(), "kuka_iiwa", "model.urdf")


def flange_to_peg(peg_length_m):
    """Pose of the peg frame in link 7's frame: tip at the far end, +z back to the flange."""
    p = np.array([0.0, 0.0, FLANGE_OFFSET_M + peg_length_m])
    r = np.diag([1.0, -1.0, -1.0])  # a half turn about x
    return p, r


def _floats(text):
    return [float(v) for v in text.split()]


def urdf_chain():
    """The iiwa URDF's links from the base outwards: joint and inertial data per link.

    The PyBullet adapter reads it here rather than with ``loadURDF`` because the URDF importer gives every
    mesh a fixed 1 mm collision margin that ``changeDynamics`` cannot reach inside a
    compound shape; ``createMultiBody`` builds the same tree with shapes made here.
    """
    root = ET.parse(urdf_path()).getroot()
    links = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        inertia = inertial.find("inertia").attrib
        if any(float(inertia.get(k, 0.0)) != 0.0 for k in ("ixy", "ixz", "iyz")):
            raise ConfigError("the robot URDF has off-diagonal link inertia, which this adapter does not build")
        origin = inertial.find("origin")
        links[link.get("name")] = {
            "mass": float(inertial.find("mass").get("value")),
            "com": _floats(origin.get("xyz", "0 0 0")),
            "com_rpy": _floats(origin.get("rpy", "0 0 0")),
            "inertia": [float(inertia[k]) for k in ("ixx", "iyy", "izz")],
        }
    chain = []
    for joint in root.findall("joint"):
        origin = joint.find("origin")
        limit = joint.find("limit")
        chain.append({
            "name": joint.get("name"),
            "parent": joint.find("parent").get("link"),
            "child": joint.find("child").get("link"),
            "xyz": _floats(origin.get("xyz", "0 0 0")),
            "rpy": _floats(origin.get("rpy", "0 0 0")),
            "axis": _floats(joint.find("axis").get("xyz")),
            "limits": (float(limit.get("lower")), float(limit.get("upper"))),
            **links[joint.find("child").get("link")],
        })
    base = LINK_NAMES[0]
    return links[base], chain
