"""The compiled MuJoCo scene as a `foxglove.SceneUpdate`: one frame-locked entity per body.

Every geom becomes a Foxglove primitive in its body's frame (the frames come from `/tf`): boxes, spheres,
cylinders (capsules as a cylinder and two spheres), planes as thin boxes, and meshes as embedded binary STL
(`ModelPrimitive.data`). Meshes with more than `MAX_MESH_FACES` faces are replaced by their convex hull,
which MuJoCo computed for collisions anyway, so a robot with detailed meshes does not inflate every log.
"""

from __future__ import annotations

import base64
from typing import Any

import mujoco
import numpy as np

from manipctl.record.schemas import WORLD_FRAME, pose, stamp, vec3
from manipctl.sim.scene import Scene

MAX_MESH_FACES = 4000
"""Above this many faces a mesh is logged as its convex hull."""
FLOOR_HALF_SIZE = 2.0
"""Half size of the box drawn for an infinite plane [m]."""


def body_frames(scene: Scene) -> dict[int, str]:
    """Frame name of each body that is logged in `/tf`: robot links by link name, objects by object name."""
    frames = {int(body): link for link, body in scene.links.items()}
    for obj in scene.objects.values():
        frames.setdefault(obj.body_id, obj.name)
    return frames


def _stl(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary STL of a triangle mesh (vertices (n, 3) [m], faces (m, 3) vertex indices)."""
    tri = vertices[faces].astype(np.float32)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, norm, out=np.zeros_like(normals), where=norm > 0)
    record = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    record["n"] = normals
    record["v"] = tri
    header = b"manipctl".ljust(80, b"\0")
    return header + np.uint32(len(faces)).tobytes() + record.tobytes()


def _mesh_geometry(model: mujoco.MjModel, mesh: int) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of a mesh, or of its convex hull when the mesh is large and MuJoCo has the hull."""
    vadr, vnum = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    fadr, fnum = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
    vertices = np.array(model.mesh_vert[vadr:vadr + vnum], dtype=float)
    faces = np.array(model.mesh_face[fadr:fadr + fnum], dtype=int)
    gadr = int(model.mesh_graphadr[mesh])
    if fnum > MAX_MESH_FACES and gadr >= 0:
        # MuJoCo's hull graph: numvert, numface, vert_edgeadr[nv], vert_globalid[nv], edge_localid[nv + 3 nf],
        # face_globalid[3 nf] (indices into the mesh's vertices)
        graph = model.mesh_graph
        nv, nf = int(graph[gadr]), int(graph[gadr + 1])
        start = gadr + 2 + nv + nv + nv + 3 * nf
        faces = np.array(graph[start:start + 3 * nf], dtype=int).reshape(nf, 3)
    return vertices, faces


def _color(model: mujoco.MjModel, geom: int) -> dict[str, float]:
    mat = int(model.geom_matid[geom])
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[geom]
    return {"r": float(rgba[0]), "g": float(rgba[1]), "b": float(rgba[2]), "a": float(rgba[3])}


def _primitives(model: mujoco.MjModel, geom: int, out: dict[str, list[dict[str, Any]]],
                meshes: dict[int, str]) -> None:
    kind = int(model.geom_type[geom])
    size = np.array(model.geom_size[geom], dtype=float)
    pos = np.array(model.geom_pos[geom], dtype=float)
    w, x, y, z = (float(v) for v in model.geom_quat[geom])
    p = pose(pos, (x, y, z, w))
    color = _color(model, geom)
    T = mujoco.mjtGeom
    if kind == T.mjGEOM_PLANE:
        hx, hy = (float(s) if s > 0 else FLOOR_HALF_SIZE for s in size[:2])
        below = pose(pos - np.array([0.0, 0.0, 0.0005]), (x, y, z, w))
        out["cubes"].append({"pose": below, "size": vec3([2 * hx, 2 * hy, 0.001]), "color": color})
    elif kind == T.mjGEOM_BOX:
        out["cubes"].append({"pose": p, "size": vec3(2 * size), "color": color})
    elif kind == T.mjGEOM_SPHERE:
        out["spheres"].append({"pose": p, "size": vec3([2 * size[0]] * 3), "color": color})
    elif kind == T.mjGEOM_ELLIPSOID:
        out["spheres"].append({"pose": p, "size": vec3(2 * size), "color": color})
    elif kind in (T.mjGEOM_CYLINDER, T.mjGEOM_CAPSULE):
        r, half = float(size[0]), float(size[1])
        out["cylinders"].append({"pose": p, "size": vec3([2 * r, 2 * r, 2 * half]), "bottom_scale": 1.0,
                                 "top_scale": 1.0, "color": color})
        if kind == T.mjGEOM_CAPSULE:
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, np.array(model.geom_quat[geom], dtype=float))
            axis = R.reshape(3, 3)[:, 2]
            for sign in (-1.0, 1.0):
                out["spheres"].append({"pose": pose(pos + sign * half * axis, (x, y, z, w)),
                                       "size": vec3([2 * r] * 3), "color": color})
    elif kind == T.mjGEOM_MESH:
        mesh = int(model.geom_dataid[geom])
        if mesh not in meshes:
            vertices, faces = _mesh_geometry(model, mesh)
            meshes[mesh] = base64.b64encode(_stl(vertices, faces)).decode("ascii")
        out["models"].append({"pose": p, "scale": vec3([1.0, 1.0, 1.0]), "color": color, "override_color": True,
                              "url": "", "media_type": "model/stl", "data": meshes[mesh]})


def scene_update(scene: Scene, time_ns: int) -> dict[str, Any]:
    """A `foxglove.SceneUpdate` with every visible geom of the model, attached to the body frames of `/tf`."""
    model = scene.model
    frames = body_frames(scene)
    entities: dict[int, dict[str, list[dict[str, Any]]]] = {}
    meshes: dict[int, str] = {}
    for geom in range(model.ngeom):
        if float(model.geom_rgba[geom][3]) <= 0.0:
            continue
        body = int(model.geom_bodyid[geom])
        if body != 0 and body not in frames:
            continue
        lists = entities.setdefault(body, {"cubes": [], "spheres": [], "cylinders": [], "models": []})
        _primitives(model, geom, lists, meshes)
    out = []
    for body, lists in sorted(entities.items()):
        frame = WORLD_FRAME if body == 0 else frames[body]
        out.append({
            "timestamp": stamp(time_ns), "frame_id": frame, "id": f"body/{frame}", "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": True, "metadata": [], "arrows": [], "lines": [], "triangles": [], "texts": [], **lists,
        })
    # entities replace those with the same id (one per body frame); nothing is deleted, so an object removed
    # by remove_object stays drawn at its last pose
    return {"deletions": [], "entities": out}


__all__ = ["MAX_MESH_FACES", "body_frames", "scene_update"]
