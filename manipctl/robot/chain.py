"""A planning group's kinematic chain in the layout of the compiled kernels: each group joint's transform
in the frame of the nearest group joint above it, as A(q) = C + sin(q) K1 + (1 - cos(q)) K2 + q K3, with
every joint outside the group locked at the configuration the chain is built at.

The sphere checker (`manipctl.planning.spheres`) and the compiled IK (`manipctl.robot.ik_kernels`) both
evaluate forward kinematics with it (`manipctl.compiled.chain_frames`, `manipctl.compiled.chain_poses`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from manipctl.robot.model import Group

Array = np.ndarray

_REVOLUTE_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
_PRISMATIC_AXES = {"JointModelPX": (1.0, 0.0, 0.0), "JointModelPY": (0.0, 1.0, 0.0), "JointModelPZ": (0.0, 0.0, 1.0)}


class UnsupportedModel(ValueError):
    """The robot has something the compiled kernels cannot model (the pinocchio-based code still works)."""


def joint_axis(joint: pin.JointModel) -> tuple[str, Array]:
    """A 1-DoF joint's kind ("revolute" or "prismatic") and its axis in its own frame (not normalized)."""
    name = joint.shortname()
    if name in _REVOLUTE_AXES:
        return "revolute", np.asarray(_REVOLUTE_AXES[name])
    if name in _PRISMATIC_AXES:
        return "prismatic", np.asarray(_PRISMATIC_AXES[name])
    if name == "JointModelRevoluteUnaligned":
        return "revolute", np.asarray(joint.extract().axis, dtype=float)
    if name == "JointModelPrismaticUnaligned":
        return "prismatic", np.asarray(joint.extract().axis, dtype=float)
    raise UnsupportedModel(f"joint type {name} is not supported by the compiled kernels")


def _skew(u: Array) -> Array:
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


@dataclass(frozen=True)
class Chain:
    """The group's joints as kernel slots (pinocchio's topological order); frame 0 is the base, frame k + 1
    the frame of slot k."""

    joint_ids: tuple[int, ...]
    """The pinocchio joint of each slot."""
    slot_cols: Array
    """The column of the group configuration (group order) that drives each slot."""
    parent_slot: tuple[int, ...]
    """The slot of the nearest group joint above each slot (-1: the base)."""
    ancestor: tuple[int, ...]
    """Per pinocchio joint: the slot of the nearest group joint at or above it (-1: none, it is fixed)."""
    prismatic: tuple[bool, ...]
    axes: Array
    """Each slot's unit axis in its own frame (G, 3); the frame's origin is on it."""
    C: Array
    """Each slot's placement in its parent frame at q = 0 (G, 4, 4)."""
    joint_terms: Array
    """Rows 0..2 (row-major) of C, K1, K2, K3 per slot (G, 4, 12), the kernels' `joint_terms`."""
    joint_links: Array
    """Per slot: the parent frame, the configuration column, 1 for a prismatic joint (G, 3) int64."""

    def frame_of(self, joint_id: int) -> int:
        """The kernel frame that a body of pinocchio joint `joint_id` rides on (0: the base)."""
        return self.ancestor[joint_id] + 1 if joint_id > 0 else 0


def group_chain(model: pin.Model, data: pin.Data, group: Group) -> Chain:
    """The chain of `group`; `data` holds forward kinematics at the configuration that locks the other
    joints (`pin.forwardKinematics`)."""
    joint_ids = sorted(int(model.getJointId(n)) for n in group.joint_names)
    slot_cols = np.array([group.joint_names.index(model.names[j]) for j in joint_ids], dtype=int)
    slot = {j: k for k, j in enumerate(joint_ids)}
    ancestor = [-1] * model.njoints
    for j in range(1, model.njoints):
        ancestor[j] = slot[j] if j in slot else ancestor[model.parents[j]]
    parent_slot: list[int] = []
    C, K1, K2, K3, axes = [], [], [], [], []
    kinds: list[str] = []
    for j in joint_ids:
        kind, axis = joint_axis(model.joints[j])
        unit = axis / np.linalg.norm(axis)
        kinds.append(kind)
        axes.append(unit)
        p = ancestor[model.parents[j]]
        T_ref = data.oMi[joint_ids[p]] if p >= 0 else pin.SE3.Identity()
        Cj = (T_ref.actInv(data.oMi[model.parents[j]]) * model.jointPlacements[j]).homogeneous
        k1 = np.zeros((4, 4))
        k2 = np.zeros((4, 4))
        k3 = np.zeros((4, 4))
        if kind == "revolute":
            S = _skew(unit)
            k1[:3, :3] = S
            k2[:3, :3] = S @ S
        else:
            k3[:3, 3] = unit
        C.append(Cj)
        K1.append(Cj @ k1)
        K2.append(Cj @ k2)
        K3.append(Cj @ k3)
        parent_slot.append(p)
    joint_terms = np.ascontiguousarray(
        np.stack([np.asarray(C), np.asarray(K1), np.asarray(K2), np.asarray(K3)], axis=1)[:, :, :3, :]
        .reshape(len(joint_ids), 4, 12), dtype=np.float64)
    joint_links = np.array([[p + 1, col, kind == "prismatic"] for p, col, kind
                            in zip(parent_slot, slot_cols, kinds, strict=True)], dtype=np.int64).reshape(-1, 3)
    return Chain(tuple(joint_ids), slot_cols, tuple(parent_slot), tuple(ancestor),
                 tuple(kind == "prismatic" for kind in kinds),
                 np.ascontiguousarray(np.asarray(axes, dtype=np.float64).reshape(-1, 3)), np.asarray(C),
                 joint_terms, joint_links)


__all__ = ["Chain", "UnsupportedModel", "group_chain", "joint_axis"]
