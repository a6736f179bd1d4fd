"""The thesis's own kinematics of the elbow arm, written from its equations (ch. 3.2-3.3).

This module is an independent reference: it knows nothing of the URDF or Pinocchio and
implements the product-of-exponentials model of Fig. 3-5 directly, so that tests can check the
URDF-built :class:`mrr_supervisor.model.ArmModel` against the thesis.

Conventions are the thesis's (Murray, Li, Sastry): twists are ``xi = (v, w)`` with the linear
part first, wrenches ``F = (f, tau)`` with the force first, and the spatial frame S is
``mrr_base`` (on the waist axis at ground level). Lengths in m, angles in rad.

Misprints. Re-deriving (3-63)..(3-68) from (3-70) and checking numerically against the adjoint
form (3-47) shows that some printed expanded forms are wrong. The functions below implement
the corrected forms; each correction is listed in :data:`ERRATA` and marked where it is used:

* (3-65), second form, y entry: should read ``-c1 l0 + c1 s2 l1`` (the first form is right).
* (3-66), first form, x entry: ``l1 c1 c2`` should read ``l1 c1 c2 c23``.
* (3-67), first form, y entry: ``l1 s1 c2 s4 c23`` should read ``l1 s1 c2 s4 s23``.
* (3-68), second form, x entry: the ``l1`` bracket's ``c1 s2 s5 c23`` should read
  ``c1 s2 s5 s23``; y entry: ``+ c1 s2 s4 c5`` and ``- s1 s2 s5 s23`` should read
  ``- c1 s2 s4 c5`` and ``+ s1 s2 s5 s23``. The first form of (3-68) is right.
* App. B, elbow2.m: ``ks22 = -L1*c1`` should be ``-L0*c1`` as in (3-64), and
  ``r33 = -s4*c6*s23 + ...`` should be ``-s4*s6*s23 + ...`` as in (3-39).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Misprints found in ch. 3 and App. B when re-deriving; see the module docstring.
ERRATA: tuple[str, ...] = (
    "(3-65) second form, y entry: -c1 l0 + c1 s2 l1, as the first form -c1 (l0 - l1 s2) has it",
    "(3-66) first form, x entry: l1 c1 c2 c23, not l1 c1 c2",
    "(3-67) first form, y entry: l1 s1 c2 s4 s23, not l1 s1 c2 s4 c23",
    "(3-68) second form, x entry: c1 s2 s5 s23 in the l1 bracket, not c1 s2 s5 c23",
    "(3-68) second form, y entry: -c1 s2 s4 c5 and +s1 s2 s5 s23 in the l1 bracket",
    "App. B elbow2.m: ks22 = -L0*c1 (not -L1*c1); r33 = -s4*s6*s23 + ... (not -s4*c6*s23)",
)


@dataclass(frozen=True)
class ElbowArmGeometry:
    """Link lengths of the elbow arm of Fig. 3-5.

    Attributes:
        l0: height of the shoulder axis above the spatial frame S, m (0.620 in 5.3.2/App. B).
        l1: upper arm length, shoulder to elbow, m.
        l2: forearm length, elbow to the wrist centre, m.
        gripper: wrist centre to the grasp point along the gripper axis, m (5.3.2).
    """

    l0: float = 0.620
    l1: float = 0.380
    l2: float = 0.380
    gripper: float = 0.200


THESIS_GEOMETRY = ElbowArmGeometry()


def hat(w: ArrayLike) -> FloatArray:
    """Skew-symmetric matrix of a 3-vector, eq. (3-13): ``hat(w) @ x == cross(w, x)``."""
    x, y, z = np.asarray(w, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def twist_hat(xi: ArrayLike) -> FloatArray:
    """4x4 matrix of a twist ``xi = (v, w)``, eq. (3-45)."""
    xi = np.asarray(xi, dtype=float)
    out = np.zeros((4, 4))
    out[:3, :3] = hat(xi[3:])
    out[:3, 3] = xi[:3]
    return out


def rotation_exp(w: ArrayLike, theta: float) -> FloatArray:
    """Rodrigues' formula for a unit axis, eq. (3-12)."""
    W = hat(w)
    return np.eye(3) + W * np.sin(theta) + W @ W * (1.0 - np.cos(theta))


def twist_exp(xi: ArrayLike, theta: float) -> FloatArray:
    """Exponential of a revolute twist (unit ``w``), eq. (3-11), as a 4x4 homogeneous matrix."""
    xi = np.asarray(xi, dtype=float)
    v, w = xi[:3], xi[3:]
    R = rotation_exp(w, theta)
    g = np.eye(4)
    g[:3, :3] = R
    g[:3, 3] = (np.eye(3) - R) @ np.cross(w, v) + np.outer(w, w) @ v * theta  # eq. (3-16)
    return g


def adjoint(g: ArrayLike) -> FloatArray:
    """Adjoint of a rigid transformation, eq. (3-44): ``[[R, hat(p) R], [0, R]]``."""
    g = np.asarray(g, dtype=float)
    R, p = g[:3, :3], g[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[:3, 3:] = hat(p) @ R
    A[3:, 3:] = R
    return A


def inverse_transform(g: ArrayLike) -> FloatArray:
    """Inverse of a 4x4 rigid transformation."""
    g = np.asarray(g, dtype=float)
    out = np.eye(4)
    out[:3, :3] = g[:3, :3].T
    out[:3, 3] = -g[:3, :3].T @ g[:3, 3]
    return out


def joint_axes() -> FloatArray:
    """Unit joint axes w1..w6 of eq. (3-3) as the rows of a 6x3 array."""
    return np.array(
        [[0, 0, 1], [-1, 0, 0], [-1, 0, 0], [0, 0, 1], [-1, 0, 0], [0, 1, 0]], dtype=float
    )


def joint_points(geometry: ElbowArmGeometry = THESIS_GEOMETRY) -> FloatArray:
    """Points q1..q6 on the joint axes, eq. (3-53), as the rows of a 6x3 array, m."""
    l0, l1, l2 = geometry.l0, geometry.l1, geometry.l2
    return np.array(
        [
            [0, 0, l0],
            [0, 0, l0],
            [0, l1, l0],
            [0, l1 + l2, l0],
            [0, l1 + l2, l0],
            [0, l1 + l2, l0],
        ],
        dtype=float,
    )


def joint_twists(geometry: ElbowArmGeometry = THESIS_GEOMETRY) -> FloatArray:
    """Twists xi_i = (-w_i x q_i, w_i), eq. (3-2), rows i = 1..6; compare (3-4)..(3-9)."""
    w = joint_axes()
    q = joint_points(geometry)
    return np.hstack([-np.cross(w, q), w])


def reference_pose(
    offset_along_gripper: float = 0.0, geometry: ElbowArmGeometry = THESIS_GEOMETRY
) -> FloatArray:
    """g_st(0), eq. (3-1): the tool frame at the wrist centre plus an offset along +y, m."""
    g = np.eye(4)
    g[:3, 3] = [0.0, geometry.l1 + geometry.l2 + offset_along_gripper, geometry.l0]
    return g


def forward_kinematics_poe(
    theta: ArrayLike,
    offset_along_gripper: float = 0.0,
    geometry: ElbowArmGeometry = THESIS_GEOMETRY,
) -> FloatArray:
    """g_st(theta) by the product of exponentials, eq. (3-38).

    Args:
        theta: joint angles theta_1..theta_6, rad.
        offset_along_gripper: distance of the frame from the wrist centre along the gripper
            axis, m: 0 gives the thesis's wrist-centre tool frame, 0.200 the grasp point.
        geometry: link lengths.

    Returns:
        4x4 pose of the frame in the spatial frame S.
    """
    g = np.eye(4)
    for xi, angle in zip(joint_twists(geometry), np.asarray(theta, dtype=float), strict=True):
        g = g @ twist_exp(xi, angle)
    return g @ reference_pose(offset_along_gripper, geometry)


def _trig(theta: ArrayLike) -> tuple[float, ...]:
    t = np.asarray(theta, dtype=float)
    c = np.cos(t)
    s = np.sin(t)
    return (*c, *s, float(np.cos(t[1] + t[2])), float(np.sin(t[1] + t[2])))


def wrist_center_position(
    theta: ArrayLike, geometry: ElbowArmGeometry = THESIS_GEOMETRY
) -> FloatArray:
    """Closed-form p(theta), the wrist centre in S, eq. (3-39) (and (3-62)), m."""
    c1, c2, _, _, _, _, s1, s2, _, _, _, _, c23, s23 = _trig(theta)
    l0, l1, l2 = geometry.l0, geometry.l1, geometry.l2
    reach = l1 * c2 + l2 * c23
    return np.array([-s1 * reach, c1 * reach, l0 - l1 * s2 - l2 * s23])


def orientation(theta: ArrayLike) -> FloatArray:
    """Closed-form R(theta) = R1..R6, entries r_ij of eq. (3-39) as printed (checked right)."""
    c1, _, _, c4, c5, c6, s1, _, _, s4, s5, s6, c23, s23 = _trig(theta)
    r11 = c6 * (c1 * c4 - s1 * s4 * c23) + s6 * (s1 * c5 * s23 + s5 * (c1 * s4 + s1 * c4 * c23))
    r12 = -c5 * (c1 * s4 + s1 * c4 * c23) + s1 * s5 * s23
    r13 = s6 * (c1 * c4 - s1 * s4 * c23) - c6 * (s1 * c5 * s23 + s5 * (c1 * s4 + s1 * c4 * c23))
    r21 = c6 * (s1 * c4 + c1 * s4 * c23) - s6 * (c1 * c5 * s23 + s5 * (-s1 * s4 + c1 * c4 * c23))
    r22 = c5 * (-s1 * s4 + c1 * c4 * c23) - c1 * s5 * s23
    r23 = s6 * (s1 * c4 + c1 * s4 * c23) + c6 * (c1 * c5 * s23 + s5 * (-s1 * s4 + c1 * c4 * c23))
    r31 = -s4 * c6 * s23 - s6 * (c5 * c23 - c4 * s5 * s23)
    r32 = -s5 * c23 - c4 * c5 * s23
    r33 = -s4 * s6 * s23 + c6 * (c5 * c23 - c4 * s5 * s23)
    return np.array([[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]])


def spatial_jacobian_poe(
    theta: ArrayLike, geometry: ElbowArmGeometry = THESIS_GEOMETRY
) -> FloatArray:
    """Spatial Jacobian by the adjoint, eqs. (3-46), (3-47): column i = Ad(e^xi1 .. e^xi_i-1) xi_i.

    Args:
        theta: joint angles, rad.
        geometry: link lengths.

    Returns:
        6x6 J_st^s with rows (v, w): the spatial velocity of the end effector, measured at the
        origin of S, per unit joint velocity. It does not depend on where the tool frame is.
    """
    cols = []
    g = np.eye(4)
    for xi, angle in zip(joint_twists(geometry), np.asarray(theta, dtype=float), strict=True):
        cols.append(adjoint(g) @ xi)
        g = g @ twist_exp(xi, angle)
    return np.array(cols).T


def spatial_jacobian_inspection(
    theta: ArrayLike, geometry: ElbowArmGeometry = THESIS_GEOMETRY
) -> FloatArray:
    """Spatial Jacobian "by inspection", eq. (3-70).

    Built from the twist directions w_i' of (3-55)..(3-59) and the points q_i' of
    (3-60)..(3-62).
    """
    c1, c2, _, c4, c5, _, s1, s2, _, s4, s5, _, c23, s23 = _trig(theta)
    l0, l1 = geometry.l0, geometry.l1
    w = np.array(
        [
            [0.0, 0.0, 1.0],
            [-c1, -s1, 0.0],  # (3-55)
            [-c1, -s1, 0.0],  # (3-56)
            [-s1 * s23, c1 * s23, c23],  # (3-57)
            [-c1 * c4 + s1 * s4 * c23, -s1 * c4 - c1 * s4 * c23, s4 * s23],  # (3-58)
            [  # (3-59)
                -c1 * s4 * c5 - s1 * c4 * c5 * c23 + s1 * s5 * s23,
                -s1 * s4 * c5 + c1 * c4 * c5 * c23 - c1 * s5 * s23,
                -c4 * c5 * s23 - s5 * c23,
            ],
        ]
    )
    q12 = np.array([0.0, 0.0, l0])  # (3-60)
    q3 = np.array([-l1 * s1 * c2, l1 * c1 * c2, l0 - l1 * s2])  # (3-61)
    qw = wrist_center_position(theta, geometry)  # (3-62)
    points = [q12, q12, q3, qw, qw, qw]
    J = np.zeros((6, 6))
    for i in range(6):
        J[:3, i] = -np.cross(w[i], points[i])
        J[3:, i] = w[i]
    return J


def spatial_jacobian_closed_form(
    theta: ArrayLike, geometry: ElbowArmGeometry = THESIS_GEOMETRY
) -> FloatArray:
    """Spatial Jacobian from the expanded columns (3-63)..(3-68), misprints corrected.

    Args:
        theta: joint angles, rad.
        geometry: link lengths.

    Returns:
        6x6 J_st^s, rows (v, w), eq. (3-69).
    """
    c1, c2, _, c4, c5, _, s1, s2, _, s4, s5, _, c23, s23 = _trig(theta)
    l0, l1, l2 = geometry.l0, geometry.l1, geometry.l2
    xi1 = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]  # (3-63)
    xi2 = [l0 * s1, -l0 * c1, 0.0, -c1, -s1, 0.0]  # (3-64)
    xi3 = [  # (3-65), second form; y entry corrected (see ERRATA)
        s1 * l0 - s1 * s2 * l1,
        -c1 * l0 + c1 * s2 * l1,
        l1 * c2,
        -c1,
        -s1,
        0.0,
    ]
    xi4 = [  # (3-66), second form (right as printed)
        -c1 * s23 * l0 + (c1 * s2 * s23 + c1 * c2 * c23) * l1 + c1 * l2,
        -s1 * s23 * l0 + (s1 * c2 * c23 + s1 * s2 * s23) * l1 + s1 * l2,
        0.0,
        -s1 * s23,
        c1 * s23,
        c23,
    ]
    xi5 = [  # (3-67), second form (right as printed)
        (s1 * c4 + c1 * s4 * c23) * l0
        - (s1 * s2 * c4 + c1 * s2 * s4 * c23 - c1 * c2 * s4 * s23) * l1
        - s1 * c4 * s23 * l2,
        -(c1 * c4 - s1 * s4 * c23) * l0
        + (c1 * s2 * c4 - s1 * s2 * s4 * c23 + s1 * c2 * s4 * s23) * l1
        + c1 * c4 * s23 * l2,
        c2 * c4 * l1 + c4 * c23 * l2,
        -c1 * c4 + s1 * s4 * c23,
        -s1 * c4 - c1 * s4 * c23,
        s4 * s23,
    ]
    xi6 = [  # (3-68), second form, l1 brackets corrected (see ERRATA)
        -(c1 * c4 * c5 * c23 - s1 * s4 * c5 - c1 * s5 * s23) * l0
        - (c1 * s5 + s1 * s4 * c5 * s23) * l2
        - (
            c1 * c2 * c4 * c5 * s23
            - c1 * s2 * c4 * c5 * c23
            + s1 * s2 * s4 * c5
            + c1 * c2 * s5 * c23
            + c1 * s2 * s5 * s23  # printed: c1 s2 s5 c23
        )
        * l1,
        -(s1 * c4 * c5 * c23 + c1 * s4 * c5 - s1 * s5 * s23) * l0
        - (s1 * s5 - c1 * s4 * c5 * s23) * l2
        - (
            s1 * c2 * c4 * c5 * s23
            - s1 * s2 * c4 * c5 * c23
            - c1 * s2 * s4 * c5  # printed: + c1 s2 s4 c5
            + s1 * c2 * s5 * c23
            + s1 * s2 * s5 * s23  # printed: - s1 s2 s5 s23
        )
        * l1,
        c2 * s4 * c5 * l1 + s4 * c5 * c23 * l2,
        -c1 * s4 * c5 - s1 * c4 * c5 * c23 + s1 * s5 * s23,
        -s1 * s4 * c5 + c1 * c4 * c5 * c23 - c1 * s5 * s23,
        -c4 * c5 * s23 - s5 * c23,
    ]
    return np.array([xi1, xi2, xi3, xi4, xi5, xi6], dtype=float).T


def point_velocity(spatial_twist: ArrayLike, point: ArrayLike) -> FloatArray:
    """Velocity of a point moving with the body, ``(V^s)^ p`` as in eq. (3-71) / (A1.3), m/s."""
    V = np.asarray(spatial_twist, dtype=float)
    return V[:3] + np.cross(V[3:], np.asarray(point, dtype=float))
