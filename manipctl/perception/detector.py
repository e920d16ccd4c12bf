"""Grasp detection on a point cloud: ranked 6-DoF parallel-jaw grasps in the camera frame (GraspNet's output shape).

`AntipodalDetector` needs no learned model. One depth view never sees two opposite faces of an object, so
the contacts are found where a single view does see them: on the support surface's height map.

1. The support plane is fitted by RANSAC (seeded generator); points more than `min_height` above it are
   object points, rasterized into a height map (cell `cell` [m]) in a frame on the plane.
2. Surface normals are estimated on that height field (the gradient of the Gaussian-smoothed map); on an
   object's wall they are horizontal and point outward. Boundary cells (occupied, next to a free one) carry them.
3. Antipodal pairs: boundary points p1, p2 whose normals oppose each other along p1 -> p2 within the friction
   cone, with a gap inside the gripper's width range and object cells all along the segment. A contact must
   sit on a flat wall: the boundary points within half a finger width of it lie on a line (whose normal is
   then the contact normal).
4. The grasp: approach against the plane normal, closing along p1 -> p2, TCP at the segment's midpoint at half
   the object's height there (but with the finger tips `tip_clearance` above the plane and the palm
   `palm_clearance` above the object's top). Rejected when the
   open fingers or the palm (boxes, swept from the pre-grasp) contain any point above the plane.
5. Score in [0, 1]: antipodal quality x finger-pad coverage of the object's height x centering (the grasp
   line's distance from the object's centroid, which sets the gravity torque about the jaw axis).

Grasp frame (`DetectedGrasp.T_camera_grasp`): z = approach (into the object), y = closing axis, x = y x z,
origin between the finger pads. `to_tcp` turns it into the robot's TCP convention (robot.yaml axes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy import ndimage  # type: ignore[import-untyped]
from scipy.spatial import cKDTree  # type: ignore[import-untyped]


@dataclass(frozen=True)
class DetectedGrasp:
    """A grasp in the camera's optical frame."""

    T_camera_grasp: np.ndarray
    """4x4 pose of the grasp frame (z approach, y closing) in the camera frame [m]."""
    width: float
    """Object extent between the jaws [m]."""
    score: float
    """Quality in [0, 1]."""


@dataclass(frozen=True)
class GripperGeometry:
    """A simple parallel gripper: two finger boxes and a palm box, in the grasp frame (z approach, y closing).

    Defaults: the Panda hand (finger pads 17.5 x 15 x 18.5 mm centered on the TCP, palm ~6 cm behind it).
    """

    min_width: float = 0.0
    """Smallest jaw gap [m] (robot.yaml gripper width table)."""
    max_width: float = 0.08
    """Largest jaw gap [m]."""
    finger_width: float = 0.0175
    """Finger extent along the grasp x axis [m]."""
    finger_thickness: float = 0.015
    """Finger extent along the closing axis [m]."""
    finger_length: float = 0.05
    """From the finger tips back to the palm [m]."""
    pad_half_length: float = 0.00925
    """The tips reach this far beyond the grasp origin along the approach [m]; the pads cover +-this."""
    palm_size: tuple[float, float, float] = (0.06, 0.21, 0.05)
    """Palm box extents along grasp x, y, z [m], behind the fingers."""

    @staticmethod
    def from_width_table(table: list[tuple[float, float]] | list[list[float]]) -> GripperGeometry:
        """The default hand with the width range of robot.yaml's `gripper.width.table` rows (joint, width [m])."""
        widths = [float(row[1]) for row in table]
        return GripperGeometry(min_width=min(widths), max_width=max(widths))


class GraspDetector(Protocol):
    """Ranked grasps (best first) from a point cloud in the camera's optical frame."""

    def detect(self, points: np.ndarray, rng: np.random.Generator) -> list[DetectedGrasp]: ...


@dataclass(frozen=True)
class AntipodalDetector:
    """Antipodal grasps on the height map above the dominant plane (see the module docstring)."""

    gripper: GripperGeometry = GripperGeometry()
    cell: float = 0.002
    """Height-map cell size [m]."""
    min_height: float = 0.006
    """Points this far above the plane are object points [m]."""
    plane_tolerance: float = 0.003
    """RANSAC inlier distance [m]."""
    plane_iterations: int = 200
    friction_cone: float = math.radians(15.0)
    """Half-angle between a contact normal and the closing axis [rad]."""
    tip_clearance: float = 0.008
    """Finger tips stay this far above the plane [m]."""
    palm_clearance: float = 0.005
    """The palm stays this far above the object's top between the fingers [m]."""
    pre_grasp: float = 0.12
    """The fingers are swept this far back along the approach for the collision check [m]."""
    max_pairs: int = 600
    """At most this many boundary points are paired (a seeded subsample)."""
    center_scale: float = 0.01
    """Centering term: 1 / (1 + (d / center_scale)^2) for a centroid d [m] off the grasp line."""

    def detect(self, points: np.ndarray, rng: np.random.Generator) -> list[DetectedGrasp]:
        pts = np.asarray(points, dtype=float)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) < 50:
            return []
        plane = fit_plane(pts, rng, self.plane_tolerance, self.plane_iterations)
        if plane is None:
            return []
        normal, offset = plane
        # the plane frame: z = plane normal toward the camera (the camera is at the origin)
        if offset < 0.0:
            normal, offset = -normal, -offset
        # n.p + offset = height above the plane; the camera (origin) is at height `offset` > 0
        ex = np.cross(normal, [0.0, 1.0, 0.0] if abs(normal[1]) < 0.9 else [1.0, 0.0, 0.0])
        ex /= np.linalg.norm(ex)
        ey = np.cross(normal, ex)
        R_cam_plane = np.stack([ex, ey, normal], axis=1)
        origin = -offset * normal
        local = (pts - origin) @ R_cam_plane
        grasps_plane = self._detect_plane(local, rng)
        T_cam_plane = np.eye(4)
        T_cam_plane[:3, :3] = R_cam_plane
        T_cam_plane[:3, 3] = origin
        return [DetectedGrasp(T_cam_plane @ T, w, s) for T, w, s in grasps_plane]

    def _detect_plane(self, local: np.ndarray, rng: np.random.Generator) -> list[tuple[np.ndarray, float, float]]:
        """Grasps (T_plane_grasp, width, score) for points in a frame whose xy plane is the support."""
        g = self.gripper
        obj = local[local[:, 2] > self.min_height]
        if len(obj) < 10:
            return []
        c = self.cell
        lo = obj[:, :2].min(axis=0) - 3 * c - g.max_width
        ij = np.floor((obj[:, :2] - lo) / c).astype(int)
        shape = tuple(int(v) for v in ij.max(axis=0) + math.ceil(g.max_width / c) + 4)
        height = np.zeros(shape)
        np.maximum.at(height, (ij[:, 0], ij[:, 1]), obj[:, 2])
        occupied = height > 0.0
        # close one-cell holes between back-projected pixels (the pixel footprint can exceed a cell)
        occupied = ndimage.binary_closing(occupied, iterations=1) & ndimage.binary_dilation(occupied)
        height = np.where(occupied, ndimage.grey_closing(height, size=3), 0.0)
        labels, n_objects = ndimage.label(occupied)
        if n_objects == 0:
            return []
        idx = np.arange(1, n_objects + 1)
        # the centroid of each object, weighted by height (a top view's estimate of the volume centroid)
        cx = np.asarray(ndimage.sum(height * np.arange(shape[0])[:, None], labels, idx))
        cy = np.asarray(ndimage.sum(height * np.arange(shape[1])[None, :], labels, idx))
        mass = np.asarray(ndimage.sum(height, labels, idx))
        centroids = lo + (np.stack([cx, cy], axis=1) / mass[:, None] + 0.5) * c

        smooth = ndimage.gaussian_filter(height, 1.0)
        gx = ndimage.sobel(smooth, axis=0)
        gy = ndimage.sobel(smooth, axis=1)
        boundary = occupied & ~ndimage.binary_erosion(occupied, border_value=0)
        bi, bj = np.nonzero(boundary)
        grad = np.stack([gx[bi, bj], gy[bi, bj]], axis=1)
        mag = np.linalg.norm(grad, axis=1)
        keep = mag > 1e-9
        bi, bj, grad, mag = bi[keep], bj[keep], grad[keep], mag[keep]
        if len(bi) < 2:
            return []
        n2d = -grad / mag[:, None]  # outward: from high to low
        # the wall lies half a cell outward of the boundary cell's center
        p2d = lo + (np.stack([bi, bj], axis=1) + 0.5) * c + 0.5 * c * n2d
        lab = labels[bi, bj]
        # A finger pad needs a flat wall under it: the boundary points within half a pad width of a contact must lie
        # on a straight line spanning most of the pad (this rejects corners and pads hanging over an edge). The
        # line's normal is the contact normal: it is steadier than the gradient on an aliased, rotated edge.
        r = 0.5 * g.finger_width
        tree = cKDTree(p2d)
        flat = np.zeros(len(p2d), dtype=bool)
        for k, nb in enumerate(tree.query_ball_point(p2d, r)):
            if len(nb) < 3:
                continue
            x = p2d[nb] - p2d[nb].mean(axis=0)
            evals, evecs = np.linalg.eigh(x.T @ x / len(nb))
            tangent = evecs[:, 1]
            along = x @ tangent
            if math.sqrt(max(float(evals[0]), 0.0)) > 0.6 * c or float(along.max() - along.min()) < 1.5 * r:
                continue
            normal = np.array([-tangent[1], tangent[0]])
            n2d[k] = normal if float(normal @ n2d[k]) > 0.0 else -normal
            flat[k] = True
        bi, bj, n2d, p2d, lab = bi[flat], bj[flat], n2d[flat], p2d[flat], lab[flat]
        if len(bi) < 2:
            return []
        if len(bi) > self.max_pairs:
            sel = np.sort(rng.choice(len(bi), self.max_pairs, replace=False))
            bi, bj, n2d, p2d, lab = bi[sel], bj[sel], n2d[sel], p2d[sel], lab[sel]

        d = p2d[None, :, :] - p2d[:, None, :]
        dist = np.linalg.norm(d, axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = d / dist[:, :, None]
        cos1 = -np.einsum("ik,ijk->ij", n2d, u)
        cos2 = np.einsum("jk,ijk->ij", n2d, u)
        cos_mu = math.cos(self.friction_cone)
        ok = ((dist >= max(g.min_width, 2 * c)) & (dist <= g.max_width - 2 * c) & (cos1 >= cos_mu) & (cos2 >= cos_mu)
              & (lab[:, None] == lab[None, :]))
        pairs = np.argwhere(ok)
        out: list[tuple[np.ndarray, float, float]] = []
        for a, b in pairs:
            grasp = self._grasp(a, b, p2d, dist, u, cos1, cos2, height, occupied, lo, centroids[lab[a] - 1], obj)
            if grasp is not None:
                out.append(grasp)
        out.sort(key=lambda t: -t[2])
        return _suppress(out, 0.005, math.radians(10.0))

    def _grasp(self, a: int, b: int, p2d: np.ndarray, dist: np.ndarray, u: np.ndarray, cos1: np.ndarray,
               cos2: np.ndarray, height: np.ndarray, occupied: np.ndarray, lo: np.ndarray, centroid: np.ndarray,
               local: np.ndarray) -> tuple[np.ndarray, float, float] | None:
        """The grasp of contact pair (a, b) with its width and score, or None; `local`: the object points."""
        g = self.gripper
        c = self.cell
        width = float(dist[a, b])
        axis = u[a, b]
        samples = p2d[a] + np.linspace(0.1, 0.9, max(3, int(width / c))) [:, None] * (p2d[b] - p2d[a])
        cells = np.floor((samples - lo) / c).astype(int)
        inside = occupied[cells[:, 0], cells[:, 1]]
        if inside.mean() < 0.9:
            return None
        top = float(height[cells[:, 0], cells[:, 1]].max())
        center2d = 0.5 * (p2d[a] + p2d[b])
        # pads at half the object's height, but the palm above a tall object's top and the tips above the plane
        palm_limit = top - (g.finger_length - g.pad_half_length) + self.palm_clearance
        z = max(0.5 * top, palm_limit, self.tip_clearance + g.pad_half_length)
        # the grasp frame in the plane frame: approach down (-z of the plane), closing along the pair
        y_axis = np.array([axis[0], axis[1], 0.0])
        z_axis = np.array([0.0, 0.0, -1.0])
        x_axis = np.cross(y_axis, z_axis)
        T = np.eye(4)
        T[:3, :3] = np.stack([x_axis, y_axis, z_axis], axis=1)
        T[:3, 3] = [center2d[0], center2d[1], z]
        # the plane itself cannot touch the hand (the tips stay above it): only object points are checked
        if self._collides(T, local):
            return None
        antipodal = (min(float(cos1[a, b]), float(cos2[a, b])) - math.cos(self.friction_cone)) / (
            1.0 - math.cos(self.friction_cone))
        covered = min(z + g.pad_half_length, top) - max(z - g.pad_half_length, 0.0)
        coverage = max(0.0, min(1.0, covered / (2 * g.pad_half_length)))
        off = centroid - center2d
        lateral = abs(float(off[0] * x_axis[0] + off[1] * x_axis[1]))
        along = abs(float(off[0] * axis[0] + off[1] * axis[1]))
        centering = 1.0 / (1.0 + (math.hypot(lateral, along) / self.center_scale) ** 2)
        score = float(np.clip(antipodal * coverage * centering, 0.0, 1.0))
        return T, width, score

    def _collides(self, T_plane_grasp: np.ndarray, local: np.ndarray) -> bool:
        """Whether a cloud point lies in the open fingers (swept back by `pre_grasp`) or the palm."""
        g = self.gripper
        R, p = T_plane_grasp[:3, :3], T_plane_grasp[:3, 3]
        q = (local - p) @ R  # points in the grasp frame
        near = np.abs(q[:, 1]) < g.max_width / 2 + g.finger_thickness + 0.01
        q = q[near & (np.abs(q[:, 0]) < max(g.finger_width, g.palm_size[0]))]
        tip = g.pad_half_length
        back = tip - g.finger_length
        in_x = np.abs(q[:, 0]) < g.finger_width / 2
        in_z = (q[:, 2] < tip) & (q[:, 2] > back - self.pre_grasp)
        half = g.max_width / 2
        in_y = (np.abs(q[:, 1]) > half) & (np.abs(q[:, 1]) < half + g.finger_thickness)
        if np.any(in_x & in_y & in_z):
            return True
        px, py, pz = g.palm_size
        palm = ((np.abs(q[:, 0]) < px / 2) & (np.abs(q[:, 1]) < py / 2) & (q[:, 2] < back)
                & (q[:, 2] > back - pz - self.pre_grasp))
        return bool(np.any(palm))


def fit_plane(points: np.ndarray, rng: np.random.Generator, tolerance: float,
              iterations: int) -> tuple[np.ndarray, float] | None:
    """The plane n.p + d = 0 (|n| = 1) with the most inliers within `tolerance` [m], refined by least squares."""
    best: tuple[np.ndarray, float] | None = None
    best_count = 0
    n_pts = len(points)
    sample = points if n_pts <= 20_000 else points[rng.choice(n_pts, 20_000, replace=False)]
    for _ in range(iterations):
        tri = sample[rng.choice(len(sample), 3, replace=False)]
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        norm = float(np.linalg.norm(n))
        if norm < 1e-12:
            continue
        n /= norm
        d = -float(n @ tri[0])
        count = int(np.count_nonzero(np.abs(sample @ n + d) < tolerance))
        if count > best_count:
            best, best_count = (n, d), count
    if best is None:
        return None
    n, d = best
    inliers = points[np.abs(points @ n + d) < tolerance]
    centroid = inliers.mean(axis=0)
    _, _, vt = np.linalg.svd(inliers - centroid, full_matrices=False)
    n = vt[2] if float(vt[2] @ n) > 0 else -vt[2]
    return n, -float(n @ centroid)


def _suppress(grasps: list[tuple[np.ndarray, float, float]], distance: float,
              angle: float) -> list[tuple[np.ndarray, float, float]]:
    """Non-maximum suppression: drop a grasp within `distance` [m] and `angle` [rad] of a better one."""
    kept: list[tuple[np.ndarray, float, float]] = []
    cos_max = math.cos(angle)
    for T, w, s in grasps:
        duplicate = False
        for K, _, _ in kept:
            if np.linalg.norm(T[:3, 3] - K[:3, 3]) < distance:
                cos = (np.trace(K[:3, :3].T @ T[:3, :3]) - 1.0) / 2.0
                if cos > cos_max:
                    duplicate = True
                    break
        if not duplicate:
            kept.append((T, w, s))
    return kept


def to_tcp(T_grasp: np.ndarray, approach_axis: np.ndarray, closing_axis: np.ndarray) -> np.ndarray:
    """The TCP pose for a grasp-frame pose, given the TCP's approach and closing axes (in the TCP frame)."""
    a = np.asarray(approach_axis, dtype=float) / np.linalg.norm(approach_axis)
    c = np.asarray(closing_axis, dtype=float) / np.linalg.norm(closing_axis)
    # R_tcp_grasp maps grasp axes (x, y, z) = (c x a, c, a) into the TCP frame
    R_tcp_grasp = np.stack([np.cross(c, a), c, a], axis=1)
    out = np.array(T_grasp, dtype=float)
    out[:3, :3] = T_grasp[:3, :3] @ R_tcp_grasp.T
    return out


__all__ = ["AntipodalDetector", "DetectedGrasp", "GraspDetector", "GripperGeometry", "fit_plane", "to_tcp"]
