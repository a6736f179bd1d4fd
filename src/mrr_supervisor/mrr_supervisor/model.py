"""The arm model the supervisor controls with, built from the robot description (URDF).

The same URDF text the simulator loads is parsed by Pinocchio, so geometry, masses and limits
have one source. The arm is the chain of movable joints from ``base_frame`` (``mrr_base``, the
spatial frame S of thesis 5.3.2) to ``tool_frame`` (``tool``, the grasp point); any other
movable joint of the description is locked at zero and removed from the model.

Conventions:

* Joint coordinates ``q`` are one angle (rad) or displacement (m) per arm joint, in chain
  order (:attr:`ArmModel.joint_names`); a continuous joint is an angle here even though
  Pinocchio stores it as (cos, sin).
* Twists and Jacobian rows are ``(v, w)``: linear part first (Murray; Pinocchio's ``Motion``).
* Wrenches are ``(f, tau)``: force first, then moment (Pinocchio's ``Force``; thesis 3.2.1).
* Poses are 4x4 homogeneous matrices of the frame in ``base_frame``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mrr_supervisor.exceptions import (
    DimensionError,
    FrameNotFound,
    JointNotFound,
    ModelError,
    UnsupportedJoint,
)

FloatArray = NDArray[np.float64]

#: Standard gravity, m/s^2, along -z of the URDF root (REP 103: z up).
STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class JointLimits:
    """Limits of one joint as the URDF states them (``<limit>``).

    Attributes:
        lower: lowest position, rad or m (``-inf`` for a continuous joint).
        upper: highest position, rad or m (``+inf`` for a continuous joint).
        velocity: largest speed, rad/s or m/s.
        effort: largest torque (rated torque of the module), N·m or N.
    """

    lower: float
    upper: float
    velocity: float
    effort: float


@dataclass(frozen=True)
class KinematicsSample:
    """Everything one control cycle needs at one configuration, computed in one pass.

    Attributes:
        q: joint coordinates, rad.
        tool_pose: 4x4 pose of ``tool`` in ``base_frame``.
        wrist_pose: 4x4 pose of ``wrist_center`` in ``base_frame`` (None without that frame).
        body_jacobian: 6xn Jacobian of ``tool`` in ``tool`` (Pinocchio LOCAL), rows (v, w).
        spatial_jacobian: 6xn spatial Jacobian in ``base_frame``, rows (v, w), (3-46).
        gravity: n joint torques that hold the arm against gravity, g(q), N·m.
    """

    q: FloatArray
    tool_pose: FloatArray
    wrist_pose: FloatArray | None
    body_jacobian: FloatArray
    spatial_jacobian: FloatArray
    gravity: FloatArray


def _parse_urdf_joints(urdf_xml: str) -> dict[str, tuple[str, JointLimits | None]]:
    """Joint types and limits straight from the URDF text (Pinocchio drops some of them)."""
    try:
        root = ET.fromstring(urdf_xml)
    except ET.ParseError as err:
        raise ModelError(f"the robot description is not valid XML: {err}") from err
    joints: dict[str, tuple[str, JointLimits | None]] = {}
    for element in root.iter("joint"):
        name = element.get("name")
        kind = element.get("type", "")
        if name is None or element.find("parent") is None:
            continue  # e.g. a <joint> inside a <transmission>
        limit = element.find("limit")
        limits = None
        if limit is not None:
            lower = float(limit.get("lower", "0"))
            upper = float(limit.get("upper", "0"))
            if kind == "continuous":
                lower, upper = -math.inf, math.inf
            limits = JointLimits(
                lower=lower,
                upper=upper,
                velocity=float(limit.get("velocity", "inf")),
                effort=float(limit.get("effort", "inf")),
            )
        elif kind == "continuous":
            limits = JointLimits(-math.inf, math.inf, math.inf, math.inf)
        joints[name] = (kind, limits)
    return joints


class ArmModel:
    """Kinematics and gravity of the arm from its URDF, through Pinocchio.

    Args:
        urdf_xml: the robot description text (``robot_description``).
        base_frame: frame the poses and the spatial Jacobian are expressed in.
        tool_frame: end-effector frame (the grasp point); its LOCAL Jacobian is J_b.
        wrist_frame: optional frame reported by :meth:`wrist_pose` (the spherical wrist centre);
            ``None`` or an absent frame disables it only if ``require_wrist`` is False.
        require_wrist: raise :class:`FrameNotFound` when ``wrist_frame`` is missing.
        gravity: gravity vector in the URDF root frame, m/s^2.

    Raises:
        ModelError: the URDF cannot be parsed or has no movable joint between the frames.
        FrameNotFound: ``base_frame``, ``tool_frame`` (or a required ``wrist_frame``) is absent.
        UnsupportedJoint: the chain holds a joint that is neither revolute nor prismatic.
    """

    def __init__(
        self,
        urdf_xml: str,
        *,
        base_frame: str = "mrr_base",
        tool_frame: str = "tool",
        wrist_frame: str | None = "wrist_center",
        require_wrist: bool = False,
        gravity: Sequence[float] = (0.0, 0.0, -STANDARD_GRAVITY),
    ) -> None:
        urdf_joints = _parse_urdf_joints(urdf_xml)
        try:
            full = pin.buildModelFromXML(urdf_xml)
        except (RuntimeError, ValueError) as err:
            raise ModelError(f"Pinocchio cannot build a model from the description: {err}") from err
        frame_names = [f.name for f in full.frames]
        for name in (base_frame, tool_frame):
            if not full.existFrame(name):
                raise FrameNotFound(name, frame_names)
        if wrist_frame is not None and not full.existFrame(wrist_frame):
            if require_wrist:
                raise FrameNotFound(wrist_frame, frame_names)
            wrist_frame = None

        base_joint = full.frames[full.getFrameId(base_frame)].parentJoint
        tool_joint = full.frames[full.getFrameId(tool_frame)].parentJoint
        upstream = set(full.supports[base_joint])
        chain = [j for j in full.supports[tool_joint] if j != 0 and j not in upstream]
        if not chain:
            raise ModelError(f"no movable joint between '{base_frame}' and '{tool_frame}'")
        locked = [j for j in range(1, full.njoints) if j not in chain]
        reference = pin.neutral(full)
        self.model: pin.Model = (
            pin.buildReducedModel(full, locked, reference) if locked else full.copy()
        )
        self.model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
        self.data: pin.Data = self.model.createData()

        names: list[str] = []
        self._idx_q: list[int] = []
        self._idx_v: list[int] = []
        self._unbounded: list[bool] = []
        limits: list[JointLimits] = []
        for jid in range(1, self.model.njoints):
            joint = self.model.joints[jid]
            name = self.model.names[jid]
            kind, urdf_limits = urdf_joints.get(name, (joint.shortname(), None))
            if joint.nv != 1 or joint.nq not in (1, 2):
                raise UnsupportedJoint(name, kind or joint.shortname())
            names.append(name)
            self._idx_q.append(joint.idx_q)
            self._idx_v.append(joint.idx_v)
            self._unbounded.append(joint.nq == 2)
            if urdf_limits is None:
                urdf_limits = JointLimits(-math.inf, math.inf, math.inf, math.inf)
            limits.append(urdf_limits)
        self.joint_names: tuple[str, ...] = tuple(names)
        self.limits: tuple[JointLimits, ...] = tuple(limits)
        # the limits as arrays, built once (the properties hand out copies)
        self._lower = np.array([lim.lower for lim in limits])
        self._upper = np.array([lim.upper for lim in limits])
        self._velocity = np.array([lim.velocity for lim in limits])
        self._effort = np.array([lim.effort for lim in limits])
        # when Pinocchio's velocity order already is the joint order (a plain chain),
        # _to_joint_order is a copy instead of a fancy-indexing gather
        self._v_in_joint_order = self._idx_v == list(range(self.model.nv))
        # likewise for q when no joint is continuous: Pinocchio's q is then the joint vector
        self._q_in_joint_order = not any(self._unbounded) and self._idx_q == list(
            range(self.model.nq)
        )
        self.base_frame = base_frame
        self.tool_frame = tool_frame
        self.wrist_frame = wrist_frame
        self._tool_id = self.model.getFrameId(tool_frame)
        self._base_id = self.model.getFrameId(base_frame)
        self._wrist_id = self.model.getFrameId(wrist_frame) if wrist_frame else None
        pin.framesForwardKinematics(self.model, self.data, self._pin_q(np.zeros(self.dof)))
        # mrr_base is upstream of every arm joint, so its placement in the root is constant.
        self._base_inv: pin.SE3 = self.data.oMf[self._base_id].inverse()
        self._base_inv_action: FloatArray = np.array(self._base_inv.action)

    # ----------------------------------------------------------------------------- helpers
    @property
    def dof(self) -> int:
        """Number of arm joints."""
        return len(self.joint_names)

    @property
    def lower_limits(self) -> FloatArray:
        """Lower position limits, rad (``-inf`` for continuous joints)."""
        return self._lower.copy()

    @property
    def upper_limits(self) -> FloatArray:
        """Upper position limits, rad (``+inf`` for continuous joints)."""
        return self._upper.copy()

    @property
    def velocity_limits(self) -> FloatArray:
        """Speed limits, rad/s."""
        return self._velocity.copy()

    @property
    def effort_limits(self) -> FloatArray:
        """Torque limits (rated module torques from the URDF), N·m."""
        return self._effort.copy()

    def joint_index(self, name: str) -> int:
        """Position of joint ``name`` in :attr:`joint_names`.

        Raises:
            JointNotFound: the name is not an arm joint.
        """
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise JointNotFound(name, self.joint_names) from None

    def clip_to_limits(self, q: ArrayLike) -> FloatArray:
        """Joint coordinates clipped into the position limits, rad."""
        return np.clip(self._check(q, "q"), self.lower_limits, self.upper_limits)

    def _check(self, x: ArrayLike, what: str) -> FloatArray:
        arr = np.asarray(x, dtype=float).reshape(-1)
        if arr.shape[0] != self.dof:
            raise DimensionError(what, self.dof, arr.shape[0])
        return arr

    def _pin_q(self, q: ArrayLike) -> FloatArray:
        """Pinocchio configuration vector for joint coordinates ``q`` (rad)."""
        q = self._check(q, "q")
        if self._q_in_joint_order:
            return q.copy()
        out = np.zeros(self.model.nq)
        for k, value in enumerate(q):
            i = self._idx_q[k]
            if self._unbounded[k]:
                out[i] = math.cos(value)
                out[i + 1] = math.sin(value)
            else:
                out[i] = value
        return out

    def _pin_v(self, qdot: ArrayLike) -> FloatArray:
        qdot = self._check(qdot, "qdot")
        out = np.zeros(self.model.nv)
        out[self._idx_v] = qdot
        return out

    def _to_joint_order(self, v_vector: FloatArray) -> FloatArray:
        """The velocity-space columns in joint order, always a new array (never Pinocchio's)."""
        if self._v_in_joint_order:
            return np.array(v_vector)
        return np.asarray(v_vector)[..., self._idx_v]

    def _jacobian_in_joint_order(self, jacobian: FloatArray) -> FloatArray:
        # eigenpy hands a 6x1 Jacobian (a one-joint chain) over as a vector of 6: keep it 6xn
        return self._to_joint_order(np.asarray(jacobian).reshape(6, self.model.nv))

    def _pose_in_base(self, frame_id: int) -> FloatArray:
        return np.array((self._base_inv * self.data.oMf[frame_id]).homogeneous)

    # ----------------------------------------------------------------------------- queries
    def frame_pose(self, q: ArrayLike, frame: str) -> FloatArray:
        """Pose of any frame of the model in ``base_frame`` at ``q``.

        Args:
            q: joint coordinates, rad.
            frame: frame name.

        Returns:
            4x4 homogeneous matrix.

        Raises:
            FrameNotFound: no such frame.
        """
        if not self.model.existFrame(frame):
            raise FrameNotFound(frame, [f.name for f in self.model.frames])
        pin.framesForwardKinematics(self.model, self.data, self._pin_q(q))
        return self._pose_in_base(self.model.getFrameId(frame))

    def tool_pose(self, q: ArrayLike) -> FloatArray:
        """Pose of ``tool`` in ``base_frame``, 4x4; compare g_st of (3-38) with a gripper offset."""
        pin.framesForwardKinematics(self.model, self.data, self._pin_q(q))
        return self._pose_in_base(self._tool_id)

    def wrist_pose(self, q: ArrayLike) -> FloatArray:
        """Pose of ``wrist_center`` in ``base_frame``, 4x4; its position is p(theta) of (3-39).

        Raises:
            FrameNotFound: the description has no wrist frame.
        """
        if self._wrist_id is None:
            raise FrameNotFound("wrist_center", [f.name for f in self.model.frames])
        pin.framesForwardKinematics(self.model, self.data, self._pin_q(q))
        return self._pose_in_base(self._wrist_id)

    def body_jacobian(self, q: ArrayLike) -> FloatArray:
        """Body Jacobian J_b of ``tool`` (Pinocchio LOCAL), 6xn, rows (v, w) in ``tool``.

        ``J_b qdot`` is the body twist of the tool; ``J_b = Ad_{g^-1} J_s`` (thesis 3.2.1).
        """
        J = pin.computeFrameJacobian(
            self.model, self.data, self._pin_q(q), self._tool_id, pin.ReferenceFrame.LOCAL
        )
        return self._jacobian_in_joint_order(J)

    def spatial_jacobian(self, q: ArrayLike) -> FloatArray:
        """Spatial Jacobian J_st^s in ``base_frame``, 6xn, rows (v, w), eqs. (3-46), (3-47).

        Column i is the current twist of joint i measured at the origin of ``base_frame``;
        it does not depend on where the tool frame is.
        """
        J = pin.computeFrameJacobian(
            self.model, self.data, self._pin_q(q), self._tool_id, pin.ReferenceFrame.WORLD
        )
        return self._base_inv_action @ self._jacobian_in_joint_order(J)

    def gravity(self, q: ArrayLike) -> FloatArray:
        """Joint torques g(q) that hold the arm still against gravity, N·m (from URDF masses)."""
        g = pin.computeGeneralizedGravity(self.model, self.data, self._pin_q(q))
        return self._to_joint_order(g)

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """Joint-space inertia matrix M(q), nxn, kg·m^2 (CRBA)."""
        M = pin.crba(self.model, self.data, self._pin_q(q))
        M = np.triu(M) + np.triu(M, 1).T
        return M[np.ix_(self._idx_v, self._idx_v)]

    def potential_energy(self, q: ArrayLike) -> float:
        """Gravitational potential energy of the arm's links relative to the URDF root, J."""
        return float(pin.computePotentialEnergy(self.model, self.data, self._pin_q(q)))

    def evaluate(self, q: ArrayLike) -> KinematicsSample:
        """Poses, Jacobians and g(q) at ``q`` in one pass: the call a control cycle makes."""
        q = self._check(q, "q").copy()
        qp = self._pin_q(q)
        pin.computeJointJacobians(self.model, self.data, qp)
        pin.updateFramePlacements(self.model, self.data)
        J_local = pin.getFrameJacobian(
            self.model, self.data, self._tool_id, pin.ReferenceFrame.LOCAL
        )
        J_world = pin.getFrameJacobian(
            self.model, self.data, self._tool_id, pin.ReferenceFrame.WORLD
        )
        tool = self._pose_in_base(self._tool_id)
        wrist = self._pose_in_base(self._wrist_id) if self._wrist_id is not None else None
        g = pin.computeGeneralizedGravity(self.model, self.data, qp)
        return KinematicsSample(
            q=q,
            tool_pose=tool,
            wrist_pose=wrist,
            body_jacobian=self._jacobian_in_joint_order(J_local),
            spatial_jacobian=self._base_inv_action @ self._jacobian_in_joint_order(J_world),
            gravity=self._to_joint_order(g),
        )
