"""Builds the MuJoCo model: robosuite's PandaOmron composed with the project's kitchen MJCF."""

from __future__ import annotations

import copy
import functools
import logging
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from when2ask_manip.paths import asset_path

# Names in the composed model (robosuite's prefixes: robot0_, mobilebase0_, gripper0_).
ARM_JOINTS = tuple(f"robot0_joint{i}" for i in range(1, 8))
BASE_JOINTS = ("mobilebase0_joint_mobile_forward", "mobilebase0_joint_mobile_side",
               "mobilebase0_joint_mobile_yaw")
TORSO_JOINT = "mobilebase0_joint_torso_height"
FINGER_JOINTS = ("gripper0_finger_joint1", "gripper0_finger_joint2")
ARM_ACTUATORS = tuple(f"robot0_torq_j{i}" for i in range(1, 8))
BASE_ACTUATORS = ("mobilebase0_actuator_mobile_forward", "mobilebase0_actuator_mobile_side",
                  "mobilebase0_actuator_mobile_yaw")
TORSO_ACTUATOR = "mobilebase0_actuator_torso_height"
FINGER_ACTUATORS = ("gripper0_gripper_finger_joint1", "gripper0_gripper_finger_joint2")
GRIP_SITE = "gripper0_grip_site"
EEF_BODY = "gripper0_eef"
HEAD_CAMERA = "head_depth"
GRASP_WELD = "grasp_weld"
ROBOT_ROOT_BODY = "mobilebase0_support"  # bodies from here down get gravity compensation
FINGER_PAD_GEOMS = ("gripper0_finger1_pad_collision", "gripper0_finger2_pad_collision")

# Arm rest pose: robosuite's PandaOmron initial joint positions (gripper down, in front).
ARM_REST_QPOS = np.array([0.0, np.pi / 16 - 0.2, 0.0, -np.pi / 2 - np.pi / 3, 0.0, np.pi - 0.4,
                          np.pi / 4])
TORSO_HEIGHT = 0.2  # m, robosuite's preset torso lift for PandaOmron

# Servo gains for the arm's joint-position control (N·m/rad, N·m·s/rad); gravity is compensated.
ARM_KP = np.array([500.0, 500.0, 400.0, 400.0, 200.0, 150.0, 80.0])
ARM_KV = np.array([50.0, 50.0, 40.0, 40.0, 15.0, 10.0, 5.0])

log = logging.getLogger(__name__)


def _errors_only(record: logging.LogRecord) -> bool:
    return record.levelno >= logging.ERROR


def _quiet_robosuite() -> None:
    """robosuite logs five setup warnings at import (no private macro file, no
    robosuite_models, no mink IK); none concerns this use of it. Its logger resets its level
    when the package loads, so the filter goes on the logger itself, which that keeps."""
    logger = logging.getLogger("robosuite_logs")
    if _errors_only not in logger.filters:
        logger.addFilter(_errors_only)


def _robosuite_world_xml() -> str:
    """robosuite's PandaOmron (arm + Omron base + Panda gripper) merged with the kitchen."""
    _quiet_robosuite()
    from robosuite.models import MujocoWorldBase
    from robosuite.models.base import MujocoXML
    from robosuite.models.bases import robot_base_factory
    from robosuite.models.grippers import gripper_factory
    from robosuite.models.robots import PandaOmron

    world = MujocoWorldBase()
    robot = PandaOmron(idn=0)
    robot.add_mobile_base(robot_base_factory("OmronMobileBase", idn=0))
    robot.add_gripper(gripper_factory("PandaGripper", idn=0))
    world.merge(robot)
    world.merge(MujocoXML(str(asset_path("kitchen.xml"))))
    return world.get_xml()


def _add_scene_elements(xml: str, head_camera_fovy: float, head_camera_pitch: float) -> str:
    """Adds the head depth camera, the grasp weld and the project's physics options."""
    root = ET.fromstring(xml)
    option = root.find("option")
    if option is None:
        option = ET.SubElement(root, "option")
    # Fluid forces and elliptic cones are robosuite defaults that cost time and buy nothing here.
    option.attrib.pop("density", None)
    option.attrib.pop("viscosity", None)
    option.set("integrator", "implicitfast")
    option.set("cone", "pyramidal")
    option.set("impratio", "1")
    option.set("iterations", "30")
    option.set("ls_iterations", "10")
    size = root.find("size")
    if size is not None:
        root.remove(size)  # robosuite's nconmax/njmax reserve far more memory than this scene uses
    support = next(b for b in root.iter("body") if b.get("name") == ROBOT_ROOT_BODY)
    # Gravity compensation must be in the MJCF: MuJoCo counts gravcomp bodies at compile time.
    for body in support.iter("body"):
        body.set("gravcomp", "1")
    support.set("gravcomp", "1")
    s, c = np.sin(head_camera_pitch), np.cos(head_camera_pitch)
    ET.SubElement(support, "camera", name=HEAD_CAMERA, pos="0.12 0 0.45",
                  xyaxes=f"0 -1 0 {s:.6f} 0 {c:.6f}", fovy=f"{head_camera_fovy:g}")
    equality = root.find("equality")
    if equality is None:
        equality = ET.SubElement(root, "equality")
    ET.SubElement(equality, "weld", name=GRASP_WELD, body1=EEF_BODY, body2="apple",
                  active="false", solref="0.01 1")
    visual = root.find("visual")
    if visual is None:
        visual = ET.SubElement(root, "visual")
    for tag, attrs in (("map", {"znear": "0.01", "zfar": "20"}),
                       ("global", {"offwidth": "1280", "offheight": "1280"}),
                       ("headlight", {"ambient": "0.35 0.35 0.35", "diffuse": "0.4 0.4 0.4"})):
        element = visual.find(tag)
        if element is None:
            element = ET.SubElement(visual, tag)
        element.attrib.update(attrs)
    return ET.tostring(root, encoding="unicode")


@functools.lru_cache(maxsize=4)
def scene_xml(head_camera_fovy: float = 90.0, head_camera_pitch: float = 0.5) -> str:
    """The composed MJCF text (cached per process: robosuite's composition is the slow part)."""
    return _add_scene_elements(_robosuite_world_xml(), head_camera_fovy, head_camera_pitch)


def build_model(timestep: float, head_camera_fovy: float = 90.0,
                head_camera_pitch: float = 0.5) -> mujoco.MjModel:
    """A fresh copy of the compiled scene (each env lays out its episodes in its own model;
    the compile runs once per process and settings: a copy takes ~0.15 s, a compile ~0.9 s)."""
    return copy.deepcopy(_compiled_model(timestep, head_camera_fovy, head_camera_pitch))


@functools.lru_cache(maxsize=4)
def _compiled_model(timestep: float, head_camera_fovy: float,
                    head_camera_pitch: float) -> mujoco.MjModel:
    """Compiles the scene and turns robosuite's arm torque motors into joint-position servos.

    Position servos on the compiled model mean no Python controller runs per physics substep,
    which is what makes this runtime fast; gravity compensation on the robot's moving bodies
    keeps the servos accurate without an integral term.
    """
    model = mujoco.MjModel.from_xml_string(scene_xml(head_camera_fovy, head_camera_pitch))
    model.opt.timestep = timestep
    for name, kp, kv in zip(ARM_ACTUATORS, ARM_KP, ARM_KV, strict=False):
        _make_position_servo(model, name, kp, kv)
    _make_position_servo(model, TORSO_ACTUATOR, 20000.0, 2000.0)
    # robosuite's base joints carry 250 N of friction loss against a 600 N velocity actuator,
    # which halves the commanded speed; the velocity servo alone holds the base still.
    for name in BASE_JOINTS:
        model.dof_frictionloss[model.joint(name).dofadr[0]] = 0.0
    for name in BASE_ACTUATORS:
        model.actuator_forcerange[model.actuator(name).id] = (-3000.0, 3000.0)
    return model


def _make_position_servo(model: mujoco.MjModel, name: str, kp: float, kv: float) -> None:
    """Rewrites a torque motor as a PD position servo; its torque limit becomes a force limit."""
    act = model.actuator(name).id
    joint = model.actuator_trnid[act, 0]
    torque_limit = np.abs(model.actuator_ctrlrange[act]).max()
    model.actuator_gaintype[act] = mujoco.mjtGain.mjGAIN_FIXED
    model.actuator_biastype[act] = mujoco.mjtBias.mjBIAS_AFFINE
    model.actuator_gainprm[act, :3] = (kp, 0.0, 0.0)
    model.actuator_biasprm[act, :3] = (0.0, -kp, -kv)
    model.actuator_ctrlrange[act] = model.jnt_range[joint]
    model.actuator_ctrllimited[act] = 1
    model.actuator_forcerange[act] = (-torque_limit, torque_limit)
    model.actuator_forcelimited[act] = 1

