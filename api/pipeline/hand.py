"""A request's hand (:class:`~graspq.api.schemas.HandSpec`) as the core's fingers and
hand Jacobian J_h."""

from __future__ import annotations

import numpy as np

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.solvers import hand as H
from graspq.solvers import kinematics as K

from .. import schemas as S
from .core_fields import request_fields
from .poses import rigid_motion

JACOBIAN_MAX = 1e6  # m/s per unit joint rate: larger entries mean a mis-scaled hand


def build_fingers(hand: S.HandSpec, where: str = "hand") -> list[H.Finger]:
    """:class:`solvers.hand.Finger` objects from the request's fingers."""
    fingers = []
    for i, f in enumerate(hand.fingers):
        at = f"{where}.fingers[{i}]"
        with request_fields(at):
            if f.jacobian is not None:
                fingers.append(H.jacobian_finger(np.array(f.jacobian, float)))
                continue
            twists = np.array([K.prismatic_twist(j.axis) if j.type == "prismatic"
                               else K.revolute_twist(j.axis, j.point) for j in f.joints])
            theta = np.zeros(len(f.joints)) if f.joint_angles is None else np.array(f.joint_angles, float)
        g0 = None if f.tip is None else rigid_motion(f.tip, f"{at}.tip")
        with request_fields(at):
            fingers.append(H.serial_finger(twists, theta, g0))
    return fingers


def hand_jacobian(hand: S.HandSpec, grasp: solvers.Grasp, where: str = "hand"):
    """``(J_h, fingers, g_so)`` of the request's ``hand`` (the field named ``where``)
    holding ``grasp``."""
    if grasp.dim != 3:
        raise InvalidInput("dimension", "needs_3d", "hands need 3-D contacts")
    fingers = build_fingers(hand, where)
    g_so = None if hand.object_pose is None else rigid_motion(hand.object_pose, f"{where}.object_pose")
    k, n = grasp.num_contacts, len(fingers)
    owner = hand.contact_fingers
    if owner is None and n != k:
        raise InvalidInput(f"{where}.fingers", "count_mismatch",
                           f"{n} fingers for {k} contacts: give one finger per contact, or contact_fingers")
    if owner is not None:
        if len(owner) != k:
            raise InvalidInput(f"{where}.contact_fingers", "count_mismatch", f"must name one finger per contact ({k})")
        bad = [j for j in owner if not 0 <= j < n]
        if bad:
            raise InvalidInput(f"{where}.contact_fingers", "out_of_range",
                               f"finger indices must be 0..{n - 1}, got {bad[0]}")
    with request_fields(where):
        J = H.hand_jacobian(grasp, fingers, g_so, owner)
    if not np.isfinite(J).all() or np.abs(J).max(initial=0.0) > JACOBIAN_MAX:
        raise InvalidInput(where, "out_of_range", f"the hand Jacobian has entries above {JACOBIAN_MAX:g} "
                           "(m/s per unit joint rate): check the joint points, contact positions and object_pose")
    return J, fingers, g_so
