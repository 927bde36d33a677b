"""The robots, built in code with ``mujoco.MjSpec``: a 7-DoF arm with the Franka Panda's kinematics
and a suction cup, and a floating suction cup for fast sweeps.

The arm's link offsets follow Franka's published (modified, Craig) Denavit-Hartenberg table, and its
joint position and velocity limits are Franka's published limits. Links are capsules (visual and
massive, but not colliding); only the suction cup collides with the world. Each joint has a position
actuator; arm bodies are gravity-compensated. The suction cup is MuJoCo's adhesion actuator on the
cup body: with the control at 1 it pulls on every contact of the cup with a total force of
``gain`` newtons, so heavy or buried objects are realistically hard to lift.

Frames: the arm's base frame is the world frame shifted to ``base_pos``; the tool site ``tool``
sits at the cup's lip with its z axis pointing out of the cup (the suction axis).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from pilepick.core.errors import InvalidArgumentError

ROBOT_GROUP = 1  # rendered by default, hidden in amodal (solo) renders


@dataclass(frozen=True)
class DHLink:
    """One row of a modified Denavit-Hartenberg table: parent -> child transform.

    ``T = RotX(alpha) TransX(a) RotZ(theta) TransZ(d)`` with theta the joint angle.
    Metres and radians.
    """

    a: float
    d: float
    alpha: float


# Franka Emika Panda, from Franka's robot documentation ("Denavit-Hartenberg parameters").
PANDA_DH: tuple[DHLink, ...] = (
    DHLink(0.0, 0.333, 0.0),
    DHLink(0.0, 0.0, -np.pi / 2),
    DHLink(0.0, 0.316, np.pi / 2),
    DHLink(0.0825, 0.0, np.pi / 2),
    DHLink(-0.0825, 0.384, -np.pi / 2),
    DHLink(0.0, 0.0, np.pi / 2),
    DHLink(0.088, 0.0, np.pi / 2),
)
PANDA_FLANGE_D = 0.107  # flange along joint 7's axis, metres
PANDA_JOINT_LIMITS: tuple[tuple[float, float], ...] = (
    (-2.8973, 2.8973), (-1.7628, 1.7628), (-2.8973, 2.8973), (-3.0718, -0.0698),
    (-2.8973, 2.8973), (-0.0175, 3.7525), (-2.8973, 2.8973),
)
PANDA_VELOCITY_LIMITS: tuple[float, ...] = (2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100)  # rad/s
PANDA_LINK_MASSES: tuple[float, ...] = (3.0, 3.0, 2.5, 2.5, 2.0, 1.5, 0.8)  # kg, approximate


@dataclass(frozen=True)
class SuctionConfig:
    """The suction cup.

    Attributes:
        radius: Cup radius, metres.
        length: Cup length along the suction axis, metres.
        gain: Total adhesion force at full suction, N.
        margin: Contact margin of the cup's lip, metres: its contacts become active this far
            from a surface, like a compliant bellows, so adhesion grips before the rigid lip
            touches. (MuJoCo 4.0's ``gap`` did not make such contacts inactive, so none is set.)
        mass: Cup mass, kg.
    """

    radius: float = 0.015
    length: float = 0.08
    gain: float = 60.0
    margin: float = 0.004
    mass: float = 0.1


@dataclass(frozen=True)
class ArmConfig:
    """The arm.

    Attributes:
        base_pos: World position of the arm's base, metres.
        kp: Position-actuator stiffness, N m / rad.
        damping: Joint damping, N m s / rad.
        home: Joint angles of the home pose (out of the top camera's view), rad.
        suction: The cup at the flange.
    """

    base_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kp: float = 2000.0
    damping: float = 80.0
    home: tuple[float, ...] = (0.0, -0.9, 0.0, -2.6, 0.0, 1.75, 0.785)
    suction: SuctionConfig = field(default_factory=SuctionConfig)


def _quat_rotx(alpha: float) -> np.ndarray:
    return np.array([np.cos(alpha / 2), np.sin(alpha / 2), 0.0, 0.0])


def _link_offset(link: DHLink) -> np.ndarray:
    """Child frame origin in the parent frame for a modified DH row (joint angle 0)."""
    return np.array([link.a, -np.sin(link.alpha) * link.d, np.cos(link.alpha) * link.d])


def _add_cup(body: mujoco.MjsBody, cfg: SuctionConfig, prefix: str) -> mujoco.MjsBody:
    """The cup body along ``body``'s +z, with its collision geom and the ``tool`` site at its lip."""
    cup = body.add_body(name=f"{prefix}cup", pos=(0.0, 0.0, 0.0))
    cup.add_geom(name=f"{prefix}cup/shaft", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=(0.012, cfg.length / 2 - 0.01),
                 pos=(0, 0, cfg.length / 2 - 0.01), rgba=(0.25, 0.25, 0.28, 1), contype=0, conaffinity=0,
                 group=ROBOT_GROUP, mass=cfg.mass / 2)
    cup.add_geom(name=f"{prefix}cup/lip", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=(cfg.radius, 0.01),
                 pos=(0, 0, cfg.length - 0.01), rgba=(0.1, 0.45, 0.85, 1), group=ROBOT_GROUP,
                 margin=cfg.margin, condim=6, friction=(1.5, 0.02, 0.002),
                 mass=cfg.mass / 2)
    cup.add_site(name=f"{prefix}tool", pos=(0, 0, cfg.length), size=(0.005, 0.005, 0.005), group=ROBOT_GROUP)
    return cup


def _add_adhesion(spec: mujoco.MjSpec, cfg: SuctionConfig, prefix: str) -> None:
    act = spec.add_actuator(name=f"{prefix}suction", target=f"{prefix}cup", trntype=mujoco.mjtTrn.mjTRN_BODY)
    act.gainprm[0] = cfg.gain
    act.ctrlrange = (0.0, 1.0)
    act.ctrllimited = True


def add_arm(spec: mujoco.MjSpec, cfg: ArmConfig | None = None, prefix: str = "arm/") -> None:
    """Add the arm, its actuators and its suction cup to ``spec``.

    Names: joints ``{prefix}joint1..7``, actuators ``{prefix}act1..7`` and ``{prefix}suction``,
    the cup body ``{prefix}cup``, the tool site ``{prefix}tool``.
    """
    cfg = cfg or ArmConfig()
    if spec.compiler.degree:
        raise InvalidArgumentError("add_arm needs a spec in radians: set spec.compiler.degree = False")
    parent = spec.worldbody.add_body(name=f"{prefix}base", pos=cfg.base_pos)
    parent.add_geom(name=f"{prefix}base/geom", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=(0.09, 0.04),
                    pos=(0, 0, 0.04), rgba=(0.9, 0.9, 0.92, 1), contype=0, conaffinity=0, group=ROBOT_GROUP)
    for i, (link, limits, mass) in enumerate(zip(PANDA_DH, PANDA_JOINT_LIMITS, PANDA_LINK_MASSES), start=1):
        offset = _link_offset(link)
        body = parent.add_body(name=f"{prefix}link{i}", pos=offset, quat=_quat_rotx(link.alpha), gravcomp=1.0)
        body.add_joint(name=f"{prefix}joint{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=(0, 0, 1),
                       range=limits, limited=mujoco.mjtLimited.mjLIMITED_TRUE, damping=cfg.damping,
                       armature=0.1)
        # A capsule from the parent's origin to this joint, drawn in the parent frame.
        if np.linalg.norm(offset) > 1e-6:
            parent.add_geom(name=f"{prefix}link{i - 1}/geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                            fromto=(0, 0, 0, *offset), size=(0.05, 0, 0), rgba=(0.92, 0.92, 0.94, 1),
                            contype=0, conaffinity=0, group=ROBOT_GROUP, mass=mass)
        else:
            parent.add_geom(name=f"{prefix}link{i - 1}/geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(0.06, 0, 0),
                            rgba=(0.92, 0.92, 0.94, 1), contype=0, conaffinity=0, group=ROBOT_GROUP, mass=mass)
        act = spec.add_actuator(name=f"{prefix}act{i}", target=f"{prefix}joint{i}",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=cfg.kp)
        act.ctrlrange = limits
        act.ctrllimited = True
        parent = body
    flange = parent.add_body(name=f"{prefix}flange", pos=(0, 0, PANDA_FLANGE_D), gravcomp=1.0)
    flange.add_geom(name=f"{prefix}flange/geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                    fromto=(0, 0, -PANDA_FLANGE_D, 0, 0, 0), size=(0.04, 0, 0), rgba=(0.3, 0.3, 0.32, 1),
                    contype=0, conaffinity=0, group=ROBOT_GROUP, mass=0.5)
    cup = _add_cup(flange, cfg.suction, prefix)
    cup.gravcomp = 1.0
    _add_adhesion(spec, cfg.suction, prefix)


@dataclass(frozen=True)
class FloatingCupConfig:
    """A suction cup without an arm: a free body pulled by a mocap target through a soft weld.

    Attributes:
        home: (x, y, z) world position of the cup's tool point at home (out of view), metres.
        suction: The cup.
    """

    home: tuple[float, float, float] = (0.2, 0.0, 0.6)
    suction: SuctionConfig = field(default_factory=SuctionConfig)


def add_floating_cup(spec: mujoco.MjSpec, cfg: FloatingCupConfig | None = None, prefix: str = "float/") -> None:
    """Add a floating suction cup: mocap body ``{prefix}target`` welded to free body ``{prefix}hand``.

    The cup points down (tool z = world -z) at the home pose. Names follow :func:`add_arm`.
    """
    cfg = cfg or FloatingCupConfig()
    length = cfg.suction.length
    down = (0.0, 1.0, 0.0, 0.0)  # rotate 180 deg about x: tool z points along world -z
    start = (cfg.home[0], cfg.home[1], cfg.home[2] + length)
    spec.worldbody.add_body(name=f"{prefix}target", mocap=True, pos=start, quat=down)
    hand = spec.worldbody.add_body(name=f"{prefix}hand", pos=start, quat=down, gravcomp=1.0)
    hand.add_freejoint(name=f"{prefix}joint")
    hand.add_geom(name=f"{prefix}hand/geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=(0.03, 0.03, 0.01),
                  rgba=(0.3, 0.3, 0.32, 1), contype=0, conaffinity=0, group=ROBOT_GROUP, mass=0.5)
    cup = _add_cup(hand, cfg.suction, prefix)
    cup.gravcomp = 1.0
    weld = spec.add_equality(name=f"{prefix}weld", type=mujoco.mjtEq.mjEQ_WELD, name1=f"{prefix}target",
                             name2=f"{prefix}hand", objtype=mujoco.mjtObj.mjOBJ_BODY)
    weld.active = True
    # anchor (3), relative position (3) and quaternion (4) of the hand in the target, torque scale;
    # the last entry keeps MuJoCo's default.
    data = np.array(weld.data, dtype=float)
    data[:11] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    weld.data = data
    weld.solref = (0.02, 1.0)
    _add_adhesion(spec, cfg.suction, prefix)


def arm_only_spec(cfg: ArmConfig | None = None, prefix: str = "arm/") -> mujoco.MjSpec:
    """A spec with nothing but the arm: the model the IK solves on (no object joints in the QP)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    add_arm(spec, cfg, prefix)
    return spec
