"""Symbolic CasADi forward kinematics generated from a ``pin.Model`` (``pinocchio.casadi`` is not in the
PyPI wheel). Walks the joints in tree order: oMi = oMparent · jointPlacement · M_joint(q).

Supported joints: revolute and prismatic about X/Y/Z or an unaligned axis (all that the planar pick2d robot
and robosuite's Sawyer use). Unknown joint types raise :class:`~tamp_ocp.errors.ConfigError`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from tamp_ocp.errors import ConfigError

_AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}
SUPPORTED_JOINTS = ("JointModelR{X,Y,Z}", "JointModelP{X,Y,Z}", "JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned")


def _axis_rotation(axis: np.ndarray, angle):
    """Rodrigues' formula, symbolic in ``angle``."""
    K = ca.DM(pin.skew(axis))
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def _joint_motion(joint, qi):
    """(R, p) of the joint's own motion for its configuration ``qi`` (1 symbolic scalar)."""
    kind = joint.shortname()
    if kind in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return _axis_rotation(_AXES[kind[-1]], qi), ca.DM.zeros(3)
    if kind in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return ca.DM.eye(3), ca.DM(_AXES[kind[-1]]) * qi
    if kind == "JointModelRevoluteUnaligned":
        return _axis_rotation(np.asarray(joint.extract().axis).ravel(), qi), ca.DM.zeros(3)
    if kind == "JointModelPrismaticUnaligned":
        return ca.DM.eye(3), ca.DM(np.asarray(joint.extract().axis).ravel()) * qi
    raise ConfigError("joint type", kind, SUPPORTED_JOINTS, hint="use 1-DoF revolute/prismatic joints")


class SymbolicKinematics:
    """Symbolic placements of every joint and frame of ``model`` as functions of q (nq,).

    >>> kin = SymbolicKinematics(model)
    >>> R, p = kin.frame_placement(q_sym, "grip_site")   # casadi (3,3), (3,1)
    """

    def __init__(self, model: pin.Model):
        self.model = model
        self._functions: dict[str, ca.Function] = {}

    def joint_placements(self, q) -> list[tuple]:
        """[(R, p)] of every joint in the world, for symbolic or numeric ``q``."""
        m = self.model
        out = [(ca.DM.eye(3), ca.DM.zeros(3))]
        for i in range(1, m.njoints):
            joint = m.joints[i]
            if joint.nq != 1:
                _joint_motion(joint, None)  # raises for unsupported joints
            Rp, pp = out[m.parents[i]]
            L = m.jointPlacements[i]
            Rj, pj = _joint_motion(joint, q[joint.idx_q])
            R_local = ca.DM(L.rotation) @ Rj
            p_local = ca.DM(L.translation) + ca.DM(L.rotation) @ pj
            out.append((Rp @ R_local, pp + Rp @ p_local))
        return out

    def frame_placement(self, q, frame: str):
        """(R (3,3), p (3,)) of ``frame`` in the world."""
        fid = self.model.getFrameId(frame)
        if fid >= len(self.model.frames):
            raise ConfigError("frame", frame, [f.name for f in self.model.frames])
        f = self.model.frames[fid]
        R, p = self.joint_placements(q)[f.parentJoint]
        return R @ ca.DM(f.placement.rotation), p + R @ ca.DM(f.placement.translation)

    def frame_function(self, frame: str) -> ca.Function:
        """CasADi Function ``q -> (p (3,), R (3,3))`` for ``frame`` (cached)."""
        if frame not in self._functions:
            q = ca.SX.sym("q", self.model.nq)
            R, p = self.frame_placement(q, frame)
            self._functions[frame] = ca.Function(f"fk_{frame}", [q], [p, R], ["q"], ["p", "R"])
        return self._functions[frame]
