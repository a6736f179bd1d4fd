"""Kinematics and torque mapping of the DAUJ spherical wrist (thesis ch. 4), pure numpy.

The DAUJ (double active universal joint) has two motors, J1 and J3, whose angles theta1 and
theta3 set the wrist's output direction through an oblique joint J2 inclined at ``phi``. The
chapter describes the output in three steps, each implemented here exactly:

1. motor angles -> Z-Y'-Z' angles (alpha, beta) of (4-10): (4-11), (4-12); inverse (4-13);
2. (alpha, beta) -> the end point S of the output link (4-14) -> pitch delta and yaw gamma
   (4-15); inverse (4-16);
3. velocities and torques: J1 (4-17), (4-19), J2 (4-25), (4-26); motor torques from output
   torques (4-28); output torques from motor torques (4-29), (4-30).

Conventions (all angles in rad, torques in N·m, velocities in rad/s):

- ``pitch`` = delta = atan2(X_s, Z_s) and ``yaw`` = gamma = atan2(Y_s, Z_s) (4-15), where
  S = (X_s, Y_s, Z_s) is the output link's end point in the DAUJ base frame Σ0, whose z axis
  runs along the wrist link (the straight wrist has S on +z). To first order pitch is a
  rotation about +y of Σ0 and yaw a rotation about -x of Σ0.
- The thesis's (4-17b) and (4-18) print theta2 where theta3 is meant. Here J1 maps
  [theta1_dot, theta3_dot] and beta_dot = -Omega (theta1_dot - theta3_dot), which is what
  differentiating (4-12) gives.
- The wrist is singular when straight (beta = 0), which the thesis does not note. There J2
  loses rank (its determinant is -tan(beta) sec^2(beta) / ((1 + tan^2 beta cos^2 alpha)
  (1 + tan^2 beta sin^2 alpha)), which vanishes with beta), so (4-30) blows up while (4-28)
  stays finite.
  :func:`output_torques` therefore uses a damped inverse and reports a conditioning figure
  (see :func:`estimate_output_torques`).
- The workspace boundary beta = +-2 phi (theta1 = theta3 modulo 2 pi) is a second singularity
  (J1 loses rank, Omega = 0). :data:`DEFAULT_PHI` keeps it well outside the +-30 deg box.

Motor angles are periodic: adding 2 pi to one motor angle moves (alpha, beta) to
(alpha + pi, -beta), which is the same output direction, so :func:`forward` accepts any
multi-turn motor angles and :func:`inverse` returns angles wrapped to [-pi, pi).

The arm sees the wrist as two serial joints, ``wrist_yaw`` (+z of ``mrr_base`` at the zero pose)
and ``wrist_pitch`` (-x), as in ``urdf/assemblies/thesis_arm.yaml``. Their joint coordinates
are the DAUJ's (4-15) angles: ``wrist_pitch`` = delta and ``wrist_yaw`` = gamma, with the axes
related by the fixed rotation :data:`R_ARM_DAUJ` (see :func:`dauj_to_arm_joints`). Because both
sides use the same generalized coordinates, the torques of (4-28)/(4-30) are the joint torques
of the two URDF joints without any further mapping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from mrr_wrist.exceptions import InvalidPhi, OutOfWorkspace

#: Pitch and yaw range of the wrist, each +-30 deg (thesis 6.2), rad.
PITCH_YAW_LIMIT: Final[float] = math.radians(30.0)


def minimum_phi(limit: float = PITCH_YAW_LIMIT) -> float:
    """Return the smallest inclination angle that reaches the corners of a square workspace.

    At a corner |delta| = |gamma| = ``limit``, (4-16) gives tan(beta) = sqrt(2) tan(limit), and
    (4-12) reaches |beta| <= 2 phi, so phi >= atan(sqrt(2) tan(limit)) / 2. For the +-30 deg
    wrist this is 19.616 deg.

    Args:
        limit: half-width of the square pitch/yaw workspace, rad, in (0, pi/2).

    Returns:
        The minimum phi, rad.
    """
    return 0.5 * math.atan(math.sqrt(2.0) * math.tan(limit))


#: Default inclination angle of the oblique joint J2: 25 deg (rad).
#:
#: The thesis does not state phi. It must be at least :func:`minimum_phi` = 19.616 deg for the
#: +-30 deg corners. 25 deg is chosen because
#:
#: - it puts the workspace-boundary singularity (beta = 2 phi = 50 deg, where J1 loses rank and
#:   the motors lose all authority in beta) 10.8 deg of beta beyond the corners (beta = 39.2
#:   deg there), so no point of the +-30 deg box comes near it; at 19.6 deg the corners sit
#:   on it;
#: - the motor-to-output Jacobian J2 J1 is nearly isotropic at the corners, the hardest poses:
#:   its condition number there is 1.09 (it is exactly 1 at phi = 24.3 deg, rises to 1.9 at
#:   21 deg and 36 at 19.62 deg; ``benchmarks/phi_study.py`` prints these figures);
#: - a larger phi only costs conditioning near the straight wrist, mildly: the worst condition
#:   number on the ring beta = 15 deg goes from 3.3 (24 deg) to 3.5 (25 deg) and 4.4 (30 deg).
DEFAULT_PHI: Final[float] = math.radians(25.0)

#: :func:`estimate_output_torques` flags its result unreliable above this condition number of
#: J2 J1 (at phi = 25 deg that is within about 5 deg of the straight wrist): a motor-torque
#: error is then amplified more than ten times more in one output direction than in the other.
RELIABLE_CONDITION: Final[float] = 10.0

#: :func:`estimate_output_torques` damps the smallest singular value of J2 J1 once the
#: condition number exceeds this (at phi = 25 deg, within about 0.5 deg of the straight wrist).
DAMPING_CONDITION: Final[float] = 100.0

#: Rotation from the DAUJ base frame Σ0 (z along the wrist link, towards the gripper) to the
#: frame of the arm link that carries the wrist (``mrr_base`` orientation at the zero pose).
#: Columns are Σ0's axes in arm coordinates: x0 = -z, y0 = -x, z0 = +y. It is the rotation
#: that sends the DAUJ's pitch axis (+y0) onto the ``wrist_pitch`` axis (-x) and the yaw axis
#: (-x0) onto the ``wrist_yaw`` axis (+z); the link direction z0 then lies along +y, where the
#: arm is extended at its zero pose.
R_ARM_DAUJ: Final[np.ndarray] = np.array(
    [
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [-1.0, 0.0, 0.0],
    ]
)
R_ARM_DAUJ.setflags(write=False)

#: First-order rotation axis of the pitch delta in Σ0: tilting S from +z towards +x (4-15a).
DAUJ_PITCH_AXIS: Final[np.ndarray] = np.array([0.0, 1.0, 0.0])
#: First-order rotation axis of the yaw gamma in Σ0: tilting S from +z towards +y (4-15b).
DAUJ_YAW_AXIS: Final[np.ndarray] = np.array([-1.0, 0.0, 0.0])
#: ``wrist_pitch`` axis in the arm link frame at the zero pose (-x of mrr_base).
ARM_WRIST_PITCH_AXIS: Final[np.ndarray] = np.array([-1.0, 0.0, 0.0])
#: ``wrist_yaw`` axis in the arm link frame at the zero pose (+z of mrr_base).
ARM_WRIST_YAW_AXIS: Final[np.ndarray] = np.array([0.0, 0.0, 1.0])
for _axis in (DAUJ_PITCH_AXIS, DAUJ_YAW_AXIS, ARM_WRIST_PITCH_AXIS, ARM_WRIST_YAW_AXIS):
    _axis.setflags(write=False)

#: Sign that turns the DAUJ pitch delta into the ``wrist_pitch`` joint angle (+1 or -1).
PITCH_SIGN: Final[float] = float(np.dot(R_ARM_DAUJ @ DAUJ_PITCH_AXIS, ARM_WRIST_PITCH_AXIS))
#: Sign that turns the DAUJ yaw gamma into the ``wrist_yaw`` joint angle (+1 or -1).
YAW_SIGN: Final[float] = float(np.dot(R_ARM_DAUJ @ DAUJ_YAW_AXIS, ARM_WRIST_YAW_AXIS))

#: Motor angles (theta1, theta3) of (4-11)..(4-13), rad, at which the two motor modules read
#: zero: the straight wrist of :func:`inverse` (pitch = yaw = 0, alpha = 0). The thesis's
#: theta = 0 is the workspace boundary beta = 2 phi (fully bent), not a usable home, so the
#: motors are homed with the wrist straight and their module angles are theta - MOTOR_ZERO
#: (see :func:`module_to_motor_angles`).
MOTOR_ZERO: Final[tuple[float, float]] = (-0.5 * math.pi, 0.5 * math.pi)

_MAX_CONDITION: Final[float] = float(1.0 / np.finfo(float).eps)


def validate_phi(phi: float) -> float:
    """Check an inclination angle and return it.

    Args:
        phi: inclination angle of the oblique joint, rad.

    Returns:
        ``phi`` unchanged.

    Raises:
        InvalidPhi: unless 0 < phi < pi/4 (finite).
    """
    if not (math.isfinite(phi) and 0.0 < phi < 0.25 * math.pi):
        raise InvalidPhi(phi)
    return phi


def wrap_angle(angle: float) -> float:
    """Wrap an angle to [-pi, pi).

    Args:
        angle: angle, rad.

    Returns:
        The equivalent angle in [-pi, pi), rad.
    """
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# --------------------------------------------------------------------------------------------
# Position analysis (4.2)
# --------------------------------------------------------------------------------------------


def motor_to_ab(theta1: float, theta3: float, phi: float) -> tuple[float, float]:
    """Map motor angles to the Z-Y'-Z' angles (alpha, beta) of (4-10).

    Args:
        theta1: angle of motor J1, rad (any number of turns).
        theta3: angle of motor J3, rad (any number of turns).
        phi: inclination angle of the oblique joint, rad.

    Returns:
        (alpha, beta), rad: alpha is the longitudinal angle, not wrapped; beta, in
        [-2 phi, 2 phi], the latitudinal angle (tilt of the output link from Σ0's z).
    """
    validate_phi(phi)
    alpha = 0.5 * (theta1 + theta3) + math.pi  # eq. (4-11)
    beta = 2.0 * math.atan(math.tan(phi) * math.cos(0.5 * (theta3 - theta1)))  # eq. (4-12)
    return alpha, beta


def ab_to_pitch_yaw(alpha: float, beta: float) -> tuple[float, float]:
    """Map (alpha, beta) to pitch delta and yaw gamma through the end point S.

    Args:
        alpha: longitudinal angle, rad.
        beta: latitudinal angle, rad, |beta| < pi/2.

    Returns:
        (pitch, yaw) = (delta, gamma), rad.
    """
    # eq. (4-14) with L = 1: only the ratios of S's coordinates enter (4-15).
    x_s = math.sin(beta) * math.cos(alpha)
    y_s = math.sin(beta) * math.sin(alpha)
    z_s = math.cos(beta)
    return math.atan2(x_s, z_s), math.atan2(y_s, z_s)  # eq. (4-15a), (4-15b)


def forward(theta1: float, theta3: float, phi: float) -> tuple[float, float]:
    """Forward kinematics: motor angles to pitch and yaw, (4-11), (4-12), (4-14), (4-15).

    Args:
        theta1: angle of motor J1, rad (any number of turns).
        theta3: angle of motor J3, rad (any number of turns).
        phi: inclination angle of the oblique joint, rad.

    Returns:
        (pitch, yaw) = (delta, gamma), rad.
    """
    return ab_to_pitch_yaw(*motor_to_ab(theta1, theta3, phi))


def pitch_yaw_to_ab(pitch: float, yaw: float) -> tuple[float, float]:
    """Map pitch and yaw to (alpha, beta) with beta >= 0, eq. (4-16).

    (4-16a) is used as printed. (4-16b), beta = atan2(tan delta, cos alpha), is its tangent
    tan(beta) = tan(delta) / cos(alpha); that form returns the wrong quadrant for delta < 0
    and 0/0 on the yaw axis (cos alpha = 0), so the equivalent tan(beta) = sqrt(tan^2 delta +
    tan^2 gamma) is evaluated instead. It follows from (4-14), (4-15): tan delta = tan beta
    cos alpha and tan gamma = tan beta sin alpha.

    Args:
        pitch: delta, rad, |delta| < pi/2.
        yaw: gamma, rad, |gamma| < pi/2.

    Returns:
        (alpha, beta), rad: alpha in (-pi, pi], beta in [0, pi/2). On the straight wrist
        (pitch = yaw = 0) alpha is undefined and 0 is returned.
    """
    tan_d, tan_g = math.tan(pitch), math.tan(yaw)
    alpha = math.atan2(tan_g, tan_d)  # eq. (4-16a)
    beta = math.atan(math.hypot(tan_d, tan_g))  # eq. (4-16b), quadrant-safe form
    return alpha, beta


def ab_to_motor(alpha: float, beta: float, phi: float, *, branch: int = 1) -> tuple[float, float]:
    """Map (alpha, beta) to motor angles, eq. (4-13).

    Args:
        alpha: longitudinal angle, rad.
        beta: latitudinal angle, rad, |beta| <= 2 phi.
        phi: inclination angle of the oblique joint, rad.
        branch: +1 takes the upper signs of (4-13) (theta1 = alpha + acos(...) - pi), -1 the
            lower ones. Both reach the same output; they differ by exchanging the roles of the
            two motors.

    Returns:
        (theta1, theta3), rad, wrapped to [-pi, pi).

    Raises:
        OutOfWorkspace: if |beta| > 2 phi (beyond the reach of the oblique joint).
        ValueError: if ``branch`` is neither +1 nor -1.
    """
    validate_phi(phi)
    if branch not in (1, -1):
        raise ValueError(f"branch must be +1 or -1, got {branch!r}")
    ratio = math.tan(0.5 * beta) / math.tan(phi)
    if abs(ratio) > 1.0 + 1e-12:
        delta, gamma = ab_to_pitch_yaw(alpha, beta)
        raise OutOfWorkspace(
            delta,
            gamma,
            f"|beta| = {math.degrees(abs(beta)):.3f} deg exceeds 2 phi = "
            f"{math.degrees(2.0 * phi):.3f} deg",
        )
    half_difference = math.acos(min(1.0, max(-1.0, ratio)))
    theta1 = alpha + branch * half_difference - math.pi  # eq. (4-13a)
    theta3 = alpha - branch * half_difference - math.pi  # eq. (4-13b)
    return wrap_angle(theta1), wrap_angle(theta3)


def inverse(pitch: float, yaw: float, phi: float, *, branch: int = 1) -> tuple[float, float]:
    """Inverse kinematics: pitch and yaw to motor angles, (4-16), (4-13).

    The branch: (4-16) is taken with beta >= 0 (alpha in (-pi, pi]), (4-13) with its upper
    signs by default (``branch=+1``: theta1 - theta3 = 2 acos(cot(phi) tan(beta/2)) before
    wrapping), and the result is wrapped to [-pi, pi). The straight wrist then is
    (theta1, theta3) = (-pi/2, pi/2). On the straight wrist itself alpha is undefined; alpha =
    0 is used. ``forward(*inverse(p, y, phi), phi) == (p, y)`` holds over the whole reachable
    set, including the +-30 deg box for phi >= :func:`minimum_phi`.

    Args:
        pitch: delta, rad, |delta| < pi/2.
        yaw: gamma, rad, |gamma| < pi/2.
        phi: inclination angle of the oblique joint, rad.
        branch: +1 (default) or -1, the sign choice of (4-13), see :func:`ab_to_motor`.

    Returns:
        (theta1, theta3), rad, each in [-pi, pi).

    Raises:
        OutOfWorkspace: if the direction needs |beta| > 2 phi or |pitch|, |yaw| >= pi/2.
    """
    if not (abs(pitch) < 0.5 * math.pi and abs(yaw) < 0.5 * math.pi):
        raise OutOfWorkspace(pitch, yaw, "|pitch| and |yaw| must be below 90 deg")
    alpha, beta = pitch_yaw_to_ab(pitch, yaw)
    return ab_to_motor(alpha, beta, phi, branch=branch)


def in_workspace(
    pitch: float, yaw: float, phi: float = DEFAULT_PHI, limit: float = PITCH_YAW_LIMIT
) -> bool:
    """Tell whether a pitch/yaw pair is inside the wrist workspace.

    The workspace is |pitch| <= ``limit`` and |yaw| <= ``limit`` (+-30 deg, thesis 6.2) and
    |beta| <= 2 phi (the reach of the oblique joint, (4-12)), with beta from (4-16).

    Args:
        pitch: delta, rad.
        yaw: gamma, rad.
        phi: inclination angle of the oblique joint, rad.
        limit: pitch and yaw limit, rad.

    Returns:
        True if inside (boundary included).
    """
    return workspace_violation(pitch, yaw, phi, limit) is None


def workspace_violation(
    pitch: float, yaw: float, phi: float = DEFAULT_PHI, limit: float = PITCH_YAW_LIMIT
) -> str | None:
    """Explain why a pitch/yaw pair is outside the workspace, or return None if it is inside.

    Args:
        pitch: delta, rad.
        yaw: gamma, rad.
        phi: inclination angle of the oblique joint, rad.
        limit: pitch and yaw limit, rad.

    Returns:
        None inside the workspace, otherwise the violated bound in words.
    """
    validate_phi(phi)
    if not (math.isfinite(pitch) and math.isfinite(yaw)):
        return "pitch and yaw must be finite"
    tolerance = 1e-12
    if abs(pitch) > limit + tolerance:
        return f"|pitch| > {math.degrees(limit):.3f} deg"
    if abs(yaw) > limit + tolerance:
        return f"|yaw| > {math.degrees(limit):.3f} deg"
    if not (abs(pitch) < 0.5 * math.pi and abs(yaw) < 0.5 * math.pi):
        return "|pitch| and |yaw| must be below 90 deg"
    _, beta = pitch_yaw_to_ab(pitch, yaw)
    if beta > 2.0 * phi + tolerance:
        return (
            f"beta = {math.degrees(beta):.3f} deg exceeds 2 phi = {math.degrees(2 * phi):.3f} deg"
        )
    return None


def check_workspace(
    pitch: float, yaw: float, phi: float = DEFAULT_PHI, limit: float = PITCH_YAW_LIMIT
) -> None:
    """Raise if a pitch/yaw pair is outside the workspace (see :func:`in_workspace`).

    Args:
        pitch: delta, rad.
        yaw: gamma, rad.
        phi: inclination angle of the oblique joint, rad.
        limit: pitch and yaw limit, rad.

    Raises:
        OutOfWorkspace: with the violated bound.
    """
    reason = workspace_violation(pitch, yaw, phi, limit)
    if reason is not None:
        raise OutOfWorkspace(pitch, yaw, reason)


# --------------------------------------------------------------------------------------------
# Velocities and torques (4.3)
# --------------------------------------------------------------------------------------------


def jacobian_motor_to_ab(theta1: float, theta3: float, phi: float) -> np.ndarray:
    """J1 of (4-19): [alpha_dot, beta_dot] = J1 [theta1_dot, theta3_dot].

    With theta3 for the thesis's misprinted theta2: beta_dot = -Omega (theta1_dot - theta3_dot),
    (4-17b), and Omega of (4-17c).

    Args:
        theta1: angle of motor J1, rad.
        theta3: angle of motor J3, rad.
        phi: inclination angle of the oblique joint, rad.

    Returns:
        The 2x2 Jacobian, dimensionless (rad/rad).
    """
    validate_phi(phi)
    omega = _omega(theta1, theta3, phi)
    return np.array([[0.5, 0.5], [-omega, omega]])  # eq. (4-19)


def _omega(theta1: float, theta3: float, phi: float) -> float:
    """Omega of (4-17c), the only non-constant entry of J1 (phi already validated)."""
    half = 0.5 * (theta1 - theta3)
    tan_phi = math.tan(phi)
    return math.sin(half) * tan_phi / (1.0 + math.cos(half) ** 2 * tan_phi**2)  # eq. (4-17c)


def jacobian_ab_to_pitch_yaw(alpha: float, beta: float) -> np.ndarray:
    """J2 of (4-26): [delta_dot, gamma_dot] = J2 [alpha_dot, beta_dot].

    Args:
        alpha: longitudinal angle, rad.
        beta: latitudinal angle, rad, |beta| < pi/2.

    Returns:
        The 2x2 Jacobian, dimensionless; singular at beta = 0.
    """
    p, q, r, s = _j2_entries(alpha, beta)
    return np.array([[p, q], [r, s]])


def _j2_entries(alpha: float, beta: float) -> tuple[float, float, float, float]:
    """The entries of J2 (4-26), row by row, as floats (no array on the per-cycle path)."""
    tan_b = math.tan(beta)
    sec2_b = 1.0 / math.cos(beta) ** 2
    s_a, c_a = math.sin(alpha), math.cos(alpha)
    den_d = 1.0 + tan_b**2 * c_a**2
    den_g = 1.0 + tan_b**2 * s_a**2
    return (
        -tan_b * s_a / den_d,  # eq. (4-25a)
        sec2_b * c_a / den_d,  # eq. (4-25b)
        tan_b * c_a / den_g,  # eq. (4-25c)
        sec2_b * s_a / den_g,  # eq. (4-25d)
    )


def _motor_to_pitch_yaw_entries(
    theta1: float, theta3: float, phi: float
) -> tuple[float, float, float, float]:
    """The entries of J2 J1, row by row, as floats: the product of (4-26) and (4-19)."""
    alpha, beta = motor_to_ab(theta1, theta3, phi)  # validates phi
    omega = _omega(theta1, theta3, phi)
    p, q, r, s = _j2_entries(alpha, beta)
    # [[p, q], [r, s]] @ [[0.5, 0.5], [-omega, omega]]
    return p * 0.5 - q * omega, p * 0.5 + q * omega, r * 0.5 - s * omega, r * 0.5 + s * omega


def jacobian_motor_to_pitch_yaw(theta1: float, theta3: float, phi: float) -> np.ndarray:
    """The whole velocity map J2 J1: [delta_dot, gamma_dot] = J2 J1 [theta1_dot, theta3_dot].

    Args:
        theta1: angle of motor J1, rad.
        theta3: angle of motor J3, rad.
        phi: inclination angle of the oblique joint, rad.

    Returns:
        The 2x2 Jacobian, dimensionless (eq. (4-23) with (4-18)).
    """
    a, b, c, d = _motor_to_pitch_yaw_entries(theta1, theta3, phi)
    return np.array([[a, b], [c, d]])


def output_velocities(
    theta1: float, theta3: float, theta1_dot: float, theta3_dot: float, phi: float
) -> tuple[float, float]:
    """Pitch and yaw rates from motor rates, (4-18), (4-23).

    Args:
        theta1: angle of motor J1, rad.
        theta3: angle of motor J3, rad.
        theta1_dot: rate of motor J1, rad/s.
        theta3_dot: rate of motor J3, rad/s.
        phi: inclination angle of the oblique joint, rad.

    Returns:
        (pitch_rate, yaw_rate), rad/s.
    """
    a, b, c, d = _motor_to_pitch_yaw_entries(theta1, theta3, phi)
    return float(a * theta1_dot + b * theta3_dot), float(c * theta1_dot + d * theta3_dot)


def motor_torques(
    theta1: float, theta3: float, tau_pitch: float, tau_yaw: float, phi: float
) -> tuple[float, float]:
    """Motor torques that balance given pitch/yaw torques, eq. (4-28).

    [tau1, tau3] = J1^T J2^T [tau_delta, tau_gamma]. Well defined everywhere in the workspace,
    including the straight wrist (there the output torque component perpendicular to alpha
    needs no motor torque: the mechanism carries it).

    Args:
        theta1: angle of motor J1, rad.
        theta3: angle of motor J3, rad.
        tau_pitch: torque about the pitch (delta) coordinate, N·m.
        tau_yaw: torque about the yaw (gamma) coordinate, N·m.
        phi: inclination angle of the oblique joint, rad.

    Returns:
        (tau1, tau3), N·m at the motor outputs J1, J3.
    """
    alpha, beta = motor_to_ab(theta1, theta3, phi)  # validates phi
    omega = _omega(theta1, theta3, phi)
    p, q, r, s = _j2_entries(alpha, beta)
    # eq. (4-28): J1^T (J2^T tau), with J2 = [[p, q], [r, s]] and J1 = [[0.5, 0.5], [-omega, omega]]
    w0 = p * tau_pitch + r * tau_yaw
    w1 = q * tau_pitch + s * tau_yaw
    return float(0.5 * w0 - omega * w1), float(0.5 * w0 + omega * w1)


#: Entries of a 2x2 matrix outside [1/_SAFE_SCALE, _SAFE_SCALE] in magnitude are scaled by a
#: power of two before the determinant is formed, so that a d - b c neither overflows nor
#: underflows (2^300 is about 2e90; its square is far inside the float range).
_SAFE_SCALE: Final[float] = 2.0**300


def singular_values_2x2(a: float, b: float, c: float, d: float) -> tuple[float, float]:
    """Singular values of [[a, b], [c, d]] in closed form, largest first.

    The matrix is split into a scaled rotation and a scaled reflection,
    [[a, b], [c, d]] = [[e, -h], [h, e]] + [[f, g], [g, -f]] with e = (a + d)/2,
    f = (a - d)/2, g = (c + b)/2, h = (c - b)/2. Their scales q = hypot(e, h) and
    r = hypot(f, g) give sigma_max = q + r (a sum of two non-negative numbers: no
    cancellation). sigma_min is |det| / sigma_max with det = a d - b c rather than the
    cancelling |q - r|: exact for a diagonal or triangular matrix and 0 exactly when the
    product of the diagonals equals that of the off-diagonals, as on the straight wrist.
    Either way its absolute error is a few eps * sigma_max, like that of LAPACK's SVD.

    Args:
        a: entry (0, 0).
        b: entry (0, 1).
        c: entry (1, 0).
        d: entry (1, 1).

    Returns:
        (sigma_max, sigma_min), sigma_max >= sigma_min >= 0.

    Raises:
        ValueError: if an entry is not finite (as numpy's ``LinAlgError`` is a ValueError).
    """
    s_max, s_min_signed, _, _ = _svd_2x2_core(a, b, c, d)
    return s_max, abs(s_min_signed)


#: A 2x2 matrix row by row, ((0, 0), (0, 1), (1, 0), (1, 1)), as :func:`svd_2x2` returns one.
Matrix2x2 = tuple[float, float, float, float]


def svd_2x2(
    a: float, b: float, c: float, d: float
) -> tuple[Matrix2x2, tuple[float, float], Matrix2x2]:
    """Singular value decomposition of [[a, b], [c, d]] in closed form: U diag(s) V^T.

    With the split of :func:`singular_values_2x2`, e = q cos(t_q), h = q sin(t_q),
    f = r cos(t_r), g = r sin(t_r), the matrix is R(u) diag(q + r, q - r) R(v) with R(x) the
    rotation by x, u = (t_q + t_r) / 2 and v = (t_q - t_r) / 2 (check: R(u) q I R(v) =
    q R(t_q) and R(u) diag(r, -r) R(v) = r R(t_r) diag(1, -1)). U = R(u) and V^T = R(v),
    with U's second column negated when q - r (the signed sigma_min, det / sigma_max) is
    negative, so that both singular values are >= 0. Like ``np.linalg.svd`` the singular
    vectors are defined up to a common sign per pair, and are arbitrary (but orthonormal, and
    exact in the product) when sigma_max = sigma_min.

    Args:
        a: entry (0, 0).
        b: entry (0, 1).
        c: entry (1, 0).
        d: entry (1, 1).

    Returns:
        (U, s, V^T) as ``np.linalg.svd`` returns them, the 2x2 matrices row by row as
        4-tuples and s = (sigma_max, sigma_min), sigma_max >= sigma_min >= 0.

    Raises:
        ValueError: if an entry is not finite.
    """
    s_max, s_min_signed, u, v = _svd_2x2_core(a, b, c, d)
    cos_u, sin_u = math.cos(u), math.sin(u)
    cos_v, sin_v = math.cos(v), math.sin(v)
    # U = R(u), its second column negated when the signed sigma_min is negative
    left = (cos_u, sin_u, sin_u, -cos_u) if s_min_signed < 0.0 else (cos_u, -sin_u, sin_u, cos_u)
    return left, (s_max, abs(s_min_signed)), (cos_v, -sin_v, sin_v, cos_v)


def _svd_2x2_core(a: float, b: float, c: float, d: float) -> tuple[float, float, float, float]:
    """sigma_max, signed sigma_min and the angles u, v of :func:`svd_2x2`."""
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c) and math.isfinite(d)):
        raise ValueError(f"2x2 SVD of a matrix with a non-finite entry: {(a, b, c, d)!r}")
    largest = max(abs(a), abs(b), abs(c), abs(d))
    if largest == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    exponent = 0
    if not 1.0 / _SAFE_SCALE < largest < _SAFE_SCALE:
        # scale by a power of two: exact, and the determinant stays in range
        exponent = math.frexp(largest)[1]
        a, b, c, d = (math.ldexp(x, -exponent) for x in (a, b, c, d))
    e, f = 0.5 * (a + d), 0.5 * (a - d)
    g, h = 0.5 * (c + b), 0.5 * (c - b)
    s_max = math.hypot(e, h) + math.hypot(f, g)
    s_min = (a * d - b * c) / s_max
    if abs(s_min) > s_max:  # |det| <= sigma_max^2 holds exactly; rounding may break it
        s_min = math.copysign(s_max, s_min)
    t_q, t_r = math.atan2(h, e), math.atan2(g, f)
    if exponent:
        s_max, s_min = math.ldexp(s_max, exponent), math.ldexp(s_min, exponent)
    return s_max, s_min, 0.5 * (t_q + t_r), 0.5 * (t_q - t_r)


@dataclass(frozen=True)
class OutputTorqueEstimate:
    """Pitch/yaw torques computed from motor torques, with their conditioning.

    Attributes:
        tau_pitch: torque about the pitch (delta) coordinate, N·m.
        tau_yaw: torque about the yaw (gamma) coordinate, N·m.
        condition_number: sigma_max / sigma_min of J2 J1 (>= 1, finite: capped at 1/eps,
            about 4.5e15, on the singularity itself). It rises without bound as beta -> 0.
        damping: damping lambda applied to the smallest singular value (0 when undamped),
            dimensionless like the Jacobian.
        reliable: False when ``condition_number`` exceeds the reliability threshold; the
            torques are then dominated by motor-torque errors in one direction.
    """

    tau_pitch: float
    tau_yaw: float
    condition_number: float
    damping: float
    reliable: bool


def estimate_output_torques(
    theta1: float,
    theta3: float,
    tau1: float,
    tau3: float,
    phi: float,
    *,
    damping_condition: float = DAMPING_CONDITION,
    reliable_condition: float = RELIABLE_CONDITION,
) -> OutputTorqueEstimate:
    """Pitch/yaw torques from motor torques, eq. (4-30), damped near the straight wrist.

    (4-30) is [tau_delta, tau_gamma] = (J2^T)^-1 (J1^T)^-1 [tau1, tau3] = (J^T)^-1 tau_m with
    J = J2 J1. With the singular value decomposition J = U diag(s) V^T (in closed form,
    :func:`svd_2x2`: this runs every wrist cycle) this is U diag(1/s) V^T tau_m. Each 1/s_i
    is replaced by s_i / (s_i^2 + lambda_i^2), where
    lambda_i^2 = eps^2 (1 - (s_i/eps)^2) for s_i < eps and 0 otherwise, with eps =
    s_max / ``damping_condition`` (a damped least-squares inverse with damping only on the
    ill-conditioned direction). Consequences:

    - where the condition number is at most ``damping_condition`` the result is exactly
      (4-30) (to rounding), so it inverts :func:`motor_torques`;
    - closer to the singularity the gain of the weak direction falls continuously to 0 at
      beta = 0 and never exceeds 1/eps: the result is always finite, never NaN or inf;
    - the component of the motor torques along the weak direction (both motors the same way,
      which only turns alpha on the straight wrist) is discarded there instead of producing an
      unbounded output torque.

    Args:
        theta1: angle of motor J1, rad.
        theta3: angle of motor J3, rad.
        tau1: torque of motor J1, N·m.
        tau3: torque of motor J3, N·m.
        phi: inclination angle of the oblique joint, rad.
        damping_condition: condition number above which damping starts, > 1.
        reliable_condition: condition number above which the result is flagged unreliable.

    Returns:
        The estimate with its condition number, damping and reliability flag.

    Raises:
        ValueError: if ``damping_condition`` <= 1 or a torque is not finite.
    """
    if not damping_condition > 1.0:
        raise ValueError(f"damping_condition must exceed 1, got {damping_condition!r}")
    if not (math.isfinite(tau1) and math.isfinite(tau3)):
        raise ValueError(f"motor torques must be finite, got ({tau1!r}, {tau3!r})")
    (u00, u01, u10, u11), (s_max, s_min), (v00, v01, v10, v11) = svd_2x2(
        *_motor_to_pitch_yaw_entries(theta1, theta3, phi)
    )
    condition = s_max / s_min if s_min > s_max / _MAX_CONDITION else _MAX_CONDITION
    threshold = s_max / damping_condition
    # s_max >= threshold always (damping_condition > 1): only s_min is ever damped
    lambda_sq = threshold**2 * (1.0 - (s_min / threshold) ** 2) if s_min < threshold else 0.0
    # eq. (4-30), damped: U diag(gains) V^T [tau1, tau3]
    x0 = (v00 * tau1 + v01 * tau3) / s_max
    x1 = s_min / (s_min**2 + lambda_sq) * (v10 * tau1 + v11 * tau3)
    return OutputTorqueEstimate(
        tau_pitch=float(u00 * x0 + u01 * x1),
        tau_yaw=float(u10 * x0 + u11 * x1),
        condition_number=float(condition),
        damping=math.sqrt(lambda_sq),
        reliable=bool(condition <= reliable_condition),
    )


def output_torques(
    theta1: float, theta3: float, tau1: float, tau3: float, phi: float
) -> tuple[float, float]:
    """Pitch/yaw torques from motor torques, eq. (4-30), damped near beta = 0.

    This is :func:`estimate_output_torques` with the default damping, returning only the
    torques. Call :func:`estimate_output_torques` (or :func:`condition_number`) for the
    conditioning figure and the reliability flag.

    Args:
        theta1: angle of motor J1, rad.
        theta3: angle of motor J3, rad.
        tau1: torque of motor J1, N·m.
        tau3: torque of motor J3, N·m.
        phi: inclination angle of the oblique joint, rad.

    Returns:
        (tau_pitch, tau_yaw), N·m; always finite.
    """
    estimate = estimate_output_torques(theta1, theta3, tau1, tau3, phi)
    return estimate.tau_pitch, estimate.tau_yaw


def condition_number(theta1: float, theta3: float, phi: float) -> float:
    """Condition number sigma_max / sigma_min of J2 J1, finite (capped at 1/eps).

    Args:
        theta1: angle of motor J1, rad.
        theta3: angle of motor J3, rad.
        phi: inclination angle of the oblique joint, rad.

    Returns:
        The condition number, >= 1; it grows like 1/|beta| towards the straight wrist.
    """
    s_max, s_min = singular_values_2x2(*_motor_to_pitch_yaw_entries(theta1, theta3, phi))
    return s_max / s_min if s_min > s_max / _MAX_CONDITION else float(_MAX_CONDITION)


# --------------------------------------------------------------------------------------------
# The DAUJ in the arm
# --------------------------------------------------------------------------------------------


def link_direction(pitch: float, yaw: float) -> np.ndarray:
    """Unit vector of the output link in the DAUJ base frame Σ0, from (4-14), (4-15).

    Args:
        pitch: delta, rad, |delta| < pi/2.
        yaw: gamma, rad, |gamma| < pi/2.

    Returns:
        S / L, a unit 3-vector in Σ0 (z along the straight wrist).
    """
    direction = np.array([math.tan(pitch), math.tan(yaw), 1.0])
    return direction / np.linalg.norm(direction)


def dauj_to_arm_joints(pitch: float, yaw: float) -> tuple[float, float]:
    """Map the DAUJ pitch/yaw to the arm's joint coordinates (``wrist_yaw``, ``wrist_pitch``).

    The arm's joints use the DAUJ's (4-15) angles as their coordinates, with the signs that
    :data:`R_ARM_DAUJ` gives the axes (:data:`PITCH_SIGN`, :data:`YAW_SIGN`, both +1). The map
    also holds for rates and for torques, since the coordinates are the same.

    What this identification means geometrically: the URDF's serial chain Rz(wrist_yaw)
    Rx(-wrist_pitch) points the gripper along R_ARM_DAUJ @ link_direction(pitch, yaw) exactly
    when one of the two angles is zero, and to second order otherwise: the chain would need
    wrist_pitch = atan(tan(delta) cos(gamma)) to point exactly along the DAUJ's link (26.6
    instead of 30 deg at the +-30 deg corners, where the two directions are 3.4 deg apart), and
    it carries a small roll about the link that the roll-free DAUJ does not (the gripper roll
    joint follows it). The thesis makes the same simplification when it models the wrist as
    the serial joints w4 = z, w5 = -x of (3-3).

    Args:
        pitch: DAUJ delta, rad (or rad/s, or N·m).
        yaw: DAUJ gamma, rad (or rad/s, or N·m).

    Returns:
        (wrist_yaw, wrist_pitch) joint values in the same unit, in URDF order.
    """
    return YAW_SIGN * yaw, PITCH_SIGN * pitch


def arm_joints_to_dauj(wrist_yaw: float, wrist_pitch: float) -> tuple[float, float]:
    """Inverse of :func:`dauj_to_arm_joints`.

    Args:
        wrist_yaw: ``wrist_yaw`` joint value, rad (or rad/s, or N·m).
        wrist_pitch: ``wrist_pitch`` joint value, rad (or rad/s, or N·m).

    Returns:
        (pitch, yaw) = (delta, gamma) of the DAUJ in the same unit.
    """
    return PITCH_SIGN * wrist_pitch, YAW_SIGN * wrist_yaw


def module_to_motor_angles(
    q1: float, q3: float, zero: tuple[float, float] = MOTOR_ZERO
) -> tuple[float, float]:
    """Motor-module angles to the thesis's motor angles: theta = q + zero.

    Args:
        q1: angle the ``wrist_m1`` module reports, rad.
        q3: angle the ``wrist_m3`` module reports, rad.
        zero: thesis angles (theta1, theta3) at module angle zero, rad.

    Returns:
        (theta1, theta3), rad, as used by (4-11)..(4-30).
    """
    return q1 + zero[0], q3 + zero[1]


def motor_to_module_angles(
    theta1: float, theta3: float, zero: tuple[float, float] = MOTOR_ZERO
) -> tuple[float, float]:
    """Inverse of :func:`module_to_motor_angles`: q = theta - zero, rad."""
    return theta1 - zero[0], theta3 - zero[1]
