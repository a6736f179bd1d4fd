"""The transforms of every URDF link, as robot_state_publisher computes them. No rclpy.

For each joint of the robot description, the transform of its child link in its parent link
(REP 105 style tree, one parent per frame). Fixed joints give constant transforms
(:meth:`LinkTransforms.static`, latched by whoever publishes them); movable ones depend on the
measured joint positions (:meth:`LinkTransforms.moving`). Link poses come from the project's
Pinocchio model of the same URDF the sim and the supervisor load (one description), as
``oMf[parent]^-1 * oMf[child]``.

Frames beyond the URDF, from the sim (the case study's world, see :mod:`mrr_sim.door`):

* ``world -> cart -> mrr_base``: the cart is the mobile base. ``/sim/cart_pose`` is the pose of
  ``mrr_base`` (the URDF's root) in the world; the view and the bags publish it as
  ``world -> cart`` (the cart's link, :data:`CART_FRAME`) with ``cart -> mrr_base`` as the inverse
  of the URDF's fixed ``cart_joint`` (identity in the shipped assemblies: the cart's origin is
  on the waist axis at ground level, ``urdf/modules/lla_cart.xacro``). The published tree is
  re-rooted at the cart; the URDF is not changed, so a full-ROS ``robot_state_publisher`` on the
  same description still publishes its own ``mrr_base -> cart``;
* ``world -> door``: the door panel's hinge frame, turned by the door angle rho about -z (the
  door opens towards +x, :mod:`mrr_sim.door`).

Rotations are quaternions (x, y, z, w), translations in m.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mrr_bringup.exceptions import MrrError

#: The sim's world frame (the door frame of App. B: hinge axis at the origin, z up).
WORLD_FRAME = "world"
#: The door panel's hinge frame.
DOOR_FRAME = "door"
#: The mobile base's link (the lla_cart module of the assemblies): the child of ``world``.
CART_FRAME = "cart"


class DescriptionError(MrrError):
    """The robot description cannot give link transforms; the message says why."""


@dataclass(frozen=True)
class Transform:
    """Pose of ``child`` in ``parent``: translation (m) and rotation quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


@dataclass(frozen=True)
class UrdfJoint:
    """A joint of the URDF tree: its name, type and the links it connects."""

    name: str
    kind: str
    parent: str
    child: str


def parse_joints(urdf_xml: str) -> list[UrdfJoint]:
    """The joints of a URDF in document order.

    Raises:
        DescriptionError: not XML, or a joint lacks its parent or child link.
    """
    try:
        root = ET.fromstring(urdf_xml)
    except ET.ParseError as exc:
        raise DescriptionError(f"the robot description is not valid XML: {exc}") from exc
    joints = []
    for element in root.findall("joint"):
        parent, child = element.find("parent"), element.find("child")
        name = element.get("name", "")
        if parent is None or child is None or not parent.get("link") or not child.get("link"):
            raise DescriptionError(f"joint '{name}' lacks a parent or child link")
        joints.append(
            UrdfJoint(name, element.get("type", ""), parent.get("link"), child.get("link"))
        )
    return joints


_MOVING_KINDS = ("revolute", "continuous", "prismatic")


def _axes(urdf_xml: str) -> dict[str, tuple[float, float, float]]:
    """Each joint's unit axis, in its child frame (URDF default: +x)."""
    out = {}
    for element in ET.fromstring(urdf_xml).findall("joint"):
        axis = element.find("axis")
        text = axis.get("xyz", "1 0 0") if axis is not None else "1 0 0"
        xyz = [float(v) for v in text.split()]
        norm = math.sqrt(sum(v * v for v in xyz)) or 1.0
        out[element.get("name", "")] = (xyz[0] / norm, xyz[1] / norm, xyz[2] / norm)
    return out


def _multiply(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product of quaternions (x, y, z, w): the rotation a, then b in a's frame."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _rotate(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """A vector turned by quaternion ``q`` (x, y, z, w)."""
    x, y, z, _w = _multiply(_multiply(q, (v[0], v[1], v[2], 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)


def _transform(parent: str, child: str, se3: pin.SE3) -> Transform:
    x, y, z, w = pin.Quaternion(se3.rotation).coeffs()
    t = se3.translation
    return Transform(
        parent,
        child,
        (float(t[0]), float(t[1]), float(t[2])),
        (float(x), float(y), float(z), float(w)),
    )


def _inverse(t: Transform) -> Transform:
    """The same transform read the other way: ``child -> parent``."""
    x, y, z, w = t.rotation
    inverse = (0.0 - x, 0.0 - y, 0.0 - z, w)  # 0.0 - 0.0 is +0.0, where -0.0 would print
    tx, ty, tz = _rotate(inverse, t.translation)
    return Transform(t.child, t.parent, (0.0 - tx, 0.0 - ty, 0.0 - tz), inverse)


class LinkTransforms:
    """Parent-to-child transforms of every URDF joint (see the module docstring).

    Args:
        urdf_xml: the robot description.
        mobile_base: the link that hangs from ``world`` (:data:`CART_FRAME`). When it is a link
            below the URDF's root through fixed joints only, those joints are published reversed
            (child -> parent, inverted), so the tree reads ``world -> cart -> mrr_base``; when it
            is missing, is the root or sits behind a movable joint, ``world`` holds the root.

    Raises:
        DescriptionError: the URDF does not parse or Pinocchio cannot build a model from it.
    """

    def __init__(self, urdf_xml: str, mobile_base: str = CART_FRAME) -> None:
        self.joints = parse_joints(urdf_xml)
        try:
            self.model = pin.buildModelFromXML(urdf_xml)
        except (RuntimeError, ValueError) as exc:
            raise DescriptionError(f"Pinocchio cannot build a model: {exc}") from exc
        self.data = self.model.createData()
        links = {j.parent for j in self.joints} | {j.child for j in self.joints}
        missing = sorted(n for n in links if not self.model.existFrame(n))
        if missing:
            raise DescriptionError(f"links missing from the Pinocchio model: {', '.join(missing)}")
        self._frame = {name: self.model.getFrameId(name) for name in links}
        self.movable = [j for j in self.joints if j.kind != "fixed"]
        self.fixed = [j for j in self.joints if j.kind == "fixed"]
        #: the movable joints' names, the ones :meth:`moving` reads
        self.joint_names: tuple[str, ...] = tuple(j.name for j in self.movable)
        self.root = next(iter({j.parent for j in self.joints} - {j.child for j in self.joints}), "")
        unsupported = [j.name for j in self.movable if j.kind not in _MOVING_KINDS]
        if unsupported:
            raise DescriptionError(f"joints of unsupported type: {', '.join(unsupported)}")
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        reversed_joints = self._path_from_root(mobile_base)
        #: the frame whose parent is ``world`` (:meth:`base_transform`)
        self.base_frame = mobile_base if reversed_joints else self.root
        self._static = [
            _inverse(self._relative(j)) if j.name in reversed_joints else self._relative(j)
            for j in self.fixed
        ]
        o = self.data.oMf
        root_to_base = o[self._frame[self.root]].actInv(o[self._frame[self.base_frame]])
        self._root_to_base: pin.SE3 | None = (
            None if root_to_base.isIdentity(1e-12) else root_to_base
        )
        # A movable joint's child in its parent is T_origin * motion(q) (URDF joint semantics):
        # T_origin is the relative pose at q = 0, from the Pinocchio model; the motion is a turn
        # about, or a slide along, the joint's axis in the child frame.
        self._origin = {j.name: self._relative(j) for j in self.movable}
        self._axis = _axes(urdf_xml)
        self._positions: dict[str, float] = {j.name: 0.0 for j in self.movable}

    def _path_from_root(self, link: str) -> set[str]:
        """The fixed joints from the root down to ``link``; empty if there is no such path."""
        by_child = {j.child: j for j in self.joints}
        if link == self.root or link not in by_child:
            return set()
        path = set()
        while link in by_child:
            joint = by_child[link]
            if joint.kind != "fixed":
                return set()
            path.add(joint.name)
            link = joint.parent
        return path

    def base_transform(self, position: Sequence[float], orientation: Sequence[float]) -> Transform:
        """``world -> base_frame`` from the pose of the URDF's root in the world.

        The sim's cart pose is that pose (position m, quaternion x, y, z, w).

        Raises:
            DescriptionError: the pose is not finite or the quaternion has no length.
        """
        root = cart_transform(position, orientation, base_frame=self.base_frame)
        if self._root_to_base is None:
            return root
        x, y, z, w = root.rotation
        world_root = pin.SE3(
            pin.Quaternion(w, x, y, z).toRotationMatrix(), np.array(root.translation)
        )
        return _transform(WORLD_FRAME, self.base_frame, world_root * self._root_to_base)

    def _relative(self, joint: UrdfJoint) -> Transform:
        o = self.data.oMf
        return _transform(
            joint.parent,
            joint.child,
            o[self._frame[joint.parent]].actInv(o[self._frame[joint.child]]),
        )

    def static(self) -> list[Transform]:
        """The transforms of the fixed joints (constant: computed once).

        Those from the root to :attr:`base_frame` are reversed (see the class).
        """
        return list(self._static)

    def moving(self, positions: Mapping[str, float] | None = None) -> list[Transform]:
        """The transforms of the movable joints at ``positions`` (rad or m, by name).

        Names that are not joints of the description are ignored; joints not given keep their
        last position (0 at first).
        """
        if positions:
            for name, value in positions.items():
                if name in self._positions:
                    self._positions[name] = float(value)
        out = []
        for joint in self.movable:
            origin = self._origin[joint.name]
            ax, ay, az = self._axis.get(joint.name, (1.0, 0.0, 0.0))
            value = self._positions[joint.name]
            if joint.kind == "prismatic":
                dx, dy, dz = _rotate(origin.rotation, (ax * value, ay * value, az * value))
                tx, ty, tz = origin.translation
                moved = (tx + dx, ty + dy, tz + dz)
                out.append(Transform(joint.parent, joint.child, moved, origin.rotation))
                continue
            s, c = math.sin(value / 2.0), math.cos(value / 2.0)
            rotation = _multiply(origin.rotation, (ax * s, ay * s, az * s, c))
            out.append(Transform(joint.parent, joint.child, origin.translation, rotation))
        return out

    def positions_from(self, names: Sequence[str], values: Sequence[float]) -> dict[str, float]:
        """A joint-state layout (names, positions) as a name -> position map, checked.

        Raises:
            DescriptionError: the two lists differ in length.
        """
        if len(names) != len(values):
            raise DescriptionError(
                f"joint state has {len(names)} names but {len(values)} positions"
            )
        return dict(zip(names, (float(v) for v in values), strict=True))


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` rad about +z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def cart_transform(
    position: Sequence[float], orientation: Sequence[float], base_frame: str = "mrr_base"
) -> Transform:
    """``world -> base_frame`` at a pose (position m, quaternion x, y, z, w), as given.

    The sim's cart pose is that of ``mrr_base``; :meth:`LinkTransforms.base_transform` turns it
    into ``world -> cart``.

    Raises:
        DescriptionError: the quaternion is not finite or has no length.
    """
    qx, qy, qz, qw = (float(v) for v in orientation)
    p = tuple(float(v) for v in position)
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not math.isfinite(norm) or norm < 1e-9 or not all(math.isfinite(v) for v in p):
        raise DescriptionError(f"cart pose is not a finite pose: {position}, {orientation}")
    return Transform(
        WORLD_FRAME, base_frame, (p[0], p[1], p[2]), (qx / norm, qy / norm, qz / norm, qw / norm)
    )


def door_transform(angle: float) -> Transform:
    """``world -> door``: the hinge frame turned by the door angle ``angle`` (rad) about -z."""
    return Transform(WORLD_FRAME, DOOR_FRAME, (0.0, 0.0, 0.0), yaw_quaternion(-float(angle)))


def matrix(transform: Transform) -> np.ndarray:
    """The 4x4 homogeneous matrix of a transform."""
    x, y, z, w = transform.rotation
    out = np.eye(4)
    out[:3, :3] = pin.Quaternion(w, x, y, z).toRotationMatrix()
    out[:3, 3] = transform.translation
    return out


def chain(transforms: Sequence[Transform], target: str, source: str) -> np.ndarray:
    """Pose of frame ``source`` in frame ``target`` through a tree of transforms (4x4).

    Walks each frame up to the root through its parent; the two paths meet at a common
    ancestor, as a tf2 lookup does.

    Raises:
        DescriptionError: the frames are not connected in ``transforms``.
    """
    parent = {t.child: t for t in transforms}

    def to_root(frame: str) -> tuple[list[str], np.ndarray]:
        path, pose = [frame], np.eye(4)
        while frame in parent:
            t = parent[frame]
            pose = matrix(t) @ pose
            frame = t.parent
            path.append(frame)
            if len(path) > len(transforms) + 1:
                raise DescriptionError(f"the transforms loop at '{frame}'")
        return path, pose

    path_s, root_s = to_root(source)
    path_t, root_t = to_root(target)
    if path_s[-1] != path_t[-1]:
        raise DescriptionError(f"frames '{source}' and '{target}' are not connected")
    return np.linalg.inv(root_t) @ root_s
