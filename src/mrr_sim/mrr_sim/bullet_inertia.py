"""The joint-space mass matrix of a PyBullet body at its present pose (explicit-coupling bounds)."""

from __future__ import annotations

import numpy as np
import pybullet as pb


def present_mass_matrix(client: int, body: int) -> tuple[list[int], list[float], np.ndarray]:
    """(movable joint indices, their positions, the mass matrix over them) of ``body`` now.

    The matrix is PyBullet's ``calculateMassMatrix`` at the present joint positions, with a
    floating base's six leading rows and columns dropped, so that row k is ``movable[k]``'s.
    """
    movable = [
        i
        for i in range(pb.getNumJoints(body, physicsClientId=client))
        if pb.getJointInfo(body, i, physicsClientId=client)[2] != pb.JOINT_FIXED
    ]
    q = [pb.getJointState(body, i, physicsClientId=client)[0] for i in movable]
    mass = np.array(pb.calculateMassMatrix(body, q, physicsClientId=client))
    offset = mass.shape[0] - len(movable)
    return movable, q, mass[offset:, offset:]
