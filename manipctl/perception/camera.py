"""Simulated depth camera: MuJoCo offscreen depth of a scene camera and the point cloud in its optical frame.

Frames: the optical frame has z forward, x right, y down (image rows grow along +y). `DepthImage.depth[v, u]`
is the distance [m] along the optical z axis of the surface seen through the center of pixel (u, v), row 0 at
the top; NaN where nothing lies between the camera's near and far planes (or where the robot is, see
`exclude_robot`). A MuJoCo camera looks along its -z axis with y up, hence `R_mjcam_optical = diag(1, -1, -1)`.

Rendering needs an offscreen OpenGL context: MUJOCO_GL names the backend (`egl` when unset, which works
headless with Mesa here), OSMesa is the fallback.
"""

from __future__ import annotations

import os
from types import TracebackType

import mujoco
import numpy as np

from manipctl.detection import DepthImage, Intrinsics
from manipctl.sim.gl import OffscreenGLError, OffscreenTarget, offscreen_target
from manipctl.sim.scene import CameraInfo, Scene

R_MJCAM_OPTICAL = np.diag([1.0, -1.0, -1.0])
"""Rotation of the optical frame in MuJoCo's camera frame (its own inverse)."""


class PerceptionError(Exception):
    """Rendering or detection cannot be done (no OpenGL backend, unknown camera)."""


def camera_pose(scene: Scene, data: mujoco.MjData, name: str) -> np.ndarray:
    """`T_world_camera` (optical frame) of scene camera `name` from MuJoCo's kinematics in `data`."""
    info = _camera(scene, name)
    T = np.eye(4)
    T[:3, :3] = np.asarray(data.cam_xmat[info.camera_id], dtype=float).reshape(3, 3) @ R_MJCAM_OPTICAL
    T[:3, 3] = np.asarray(data.cam_xpos[info.camera_id], dtype=float)
    return T


def _camera(scene: Scene, name: str) -> CameraInfo:
    if name not in scene.cameras:
        raise PerceptionError(f"unknown camera '{name}'; cameras: {', '.join(scene.cameras) or '(none)'}")
    return scene.cameras[name]


def _target(model: mujoco.MjModel, width: int, height: int) -> OffscreenTarget:
    """An offscreen render target (see manipctl.sim.gl)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        return offscreen_target(model, width, height)
    except OffscreenGLError as exc:
        raise PerceptionError(str(exc)) from None


class DepthCamera:
    """Renders depth frames of one camera of a compiled scene (offscreen; call `close` or use `with`)."""

    def __init__(self, scene: Scene, name: str, *, exclude_robot: bool = True) -> None:
        """exclude_robot: blank the robot's own pixels (a self filter), so grasps are never found on the robot."""
        self.scene = scene
        self.info = _camera(scene, name)
        self.exclude_robot = exclude_robot
        m = scene.model
        w, h = self.info.width, self.info.height
        self.intrinsics = Intrinsics.from_fovy(w, h, self.info.fovy)
        self._target = _target(m, w, h)
        self._data = mujoco.MjData(m)
        self._scn, self._opt, self._con, self._rect = (self._target.scene, self._target.option,
                                                       self._target.context, self._target.rect)
        # sites (the TCP marker) and frames are drawing aids, not surfaces a sensor sees
        self._opt.sitegroup[:] = 0
        # reversed z keeps the depth resolution nearly uniform over the range
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.info.camera_id

    def render(self, data: mujoco.MjData, rng: np.random.Generator | None = None) -> DepthImage:
        """A depth frame of the state in `data` (not modified), with Gaussian depth noise drawn from `rng`."""
        m = self.scene.model
        d = self._data
        d.qpos[:] = data.qpos
        d.mocap_pos[:] = data.mocap_pos
        d.mocap_quat[:] = data.mocap_quat
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        info = self.info
        w, h = info.width, info.height
        extent = float(m.stat.extent)
        saved = (float(m.vis.map.znear), float(m.vis.map.zfar))
        # MuJoCo's clip planes are global (fractions of the model extent); set this camera's for the frame
        m.vis.map.znear, m.vis.map.zfar = info.near / extent, info.far / extent
        self._target.gl.make_current()
        try:
            mujoco.mjv_updateScene(m, d, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scn)
            zbuf = np.empty((h, w), dtype=np.float32)
            mujoco.mjr_render(self._rect, self._scn, self._con)
            mujoco.mjr_readPixels(None, zbuf, self._rect, self._con)
            robot = self._robot_mask(w, h) if self.exclude_robot else None
        finally:
            m.vis.map.znear, m.vis.map.zfar = saved
        depth = _linearize(np.flipud(zbuf).astype(float), info.near, info.far)
        if robot is not None:
            depth[robot] = np.nan
        if info.depth_noise > 0.0:
            if rng is None:
                raise PerceptionError(f"camera '{info.name}' has depth noise: a random generator is needed")
            depth = depth + rng.normal(0.0, info.depth_noise, size=depth.shape)
        return DepthImage(info.name, depth, self.intrinsics, camera_pose(self.scene, d, info.name))

    def render_color(self, data: mujoco.MjData) -> np.ndarray:
        """The same view in color, (height, width, 3) uint8, row 0 at the top (the robot included)."""
        m = self.scene.model
        d = self._data
        d.qpos[:] = data.qpos
        d.mocap_pos[:] = data.mocap_pos
        d.mocap_quat[:] = data.mocap_quat
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        w, h = self.info.width, self.info.height
        self._target.gl.make_current()
        mujoco.mjv_updateScene(m, d, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scn)
        rgb = np.empty((h, w, 3), dtype=np.uint8)
        mujoco.mjr_render(self._rect, self._scn, self._con)
        mujoco.mjr_readPixels(rgb, None, self._rect, self._con)
        return np.ascontiguousarray(np.flipud(rgb))

    def _robot_mask(self, w: int, h: int) -> np.ndarray:
        """(h, w) True where a robot geom is seen (a segmentation pass: each geom drawn in its id color)."""
        scn = self._scn
        flags = scn.flags.copy()
        scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            rgb = np.empty((h, w, 3), dtype=np.uint8)
            mujoco.mjr_render(self._rect, scn, self._con)
            mujoco.mjr_readPixels(rgb, None, self._rect, self._con)
        finally:
            np.copyto(scn.flags, flags)
        seg = np.flipud(rgb).astype(np.int64)
        segid = seg[:, :, 0] + seg[:, :, 1] * 256 + seg[:, :, 2] * 65536
        is_robot = np.zeros(scn.ngeom + 2, dtype=bool)
        robot_geoms = self.scene.robot_geom_ids
        for i in range(scn.ngeom):
            g = scn.geoms[i]
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM and int(g.objid) in robot_geoms:
                is_robot[g.segid + 1] = True
        return np.asarray(is_robot[np.clip(segid, 0, len(is_robot) - 1)], dtype=bool)

    def close(self) -> None:
        self._target.free()

    def __enter__(self) -> DepthCamera:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _linearize(z: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric depth [m] from a reversed-z buffer (1 at the near plane, 0 at the far plane); NaN outside (near, far)."""
    n, f = np.float32(near), np.float32(far)
    # OpenGL's perspective depth mapping, reversed: z = c' + d' / depth  ->  depth = d' / (z - c')
    c = np.float32(-0.5) * (-(f + n) / (f - n)) - np.float32(0.5)
    d = np.float32(-0.5) * (-(np.float32(2) * f * n) / (f - n))
    with np.errstate(divide="ignore"):
        depth = float(d) / (z + float(c))
    depth[(z <= 0.0) | (depth >= far * (1.0 - 1e-6)) | (depth <= near)] = np.nan
    return np.asarray(depth)


__all__ = [
    "R_MJCAM_OPTICAL",
    "DepthCamera",
    "PerceptionError",
    "camera_pose",
]
