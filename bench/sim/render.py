"""Headless rendering of RGB, metric z-depth and per-pixel geom ids.

One GL context per process (creating one costs 100-250 ms here) and one MjrContext per
model. Shadows and multisampling are off: with MuJoCo's defaults an RGB frame costs ~10x
more on llvmpipe, and with MSAA the depth of object edges blends with the table.
Depth and ids are read in the same flat-shaded segmentation pass, so they agree exactly.
"""

from __future__ import annotations

import copy
import os
import zlib

import mujoco
import numpy as np

from bench.errors import BenchError
from bench.sim.gl_backend import choose_gl_backend
from bench.sim.scene import HULL_GROUP

VISUAL_GROUPS = (0, 1, 2)  # group 3 (HULL_GROUP) holds collision hulls, never rendered


def _gl_context_class():
    """The headless context class for MUJOCO_GL, even if mujoco was imported before bench
    (mujoco.GLContext is fixed at mujoco's import time)."""
    backend = choose_gl_backend()
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        GLContext = mujoco.GLContext
    return GLContext


class Renderer:
    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        try:
            self._gl = _gl_context_class()(width, height)
            self._gl.make_current()
        except Exception as exc:
            raise BenchError(
                f"cannot create a headless OpenGL context with MUJOCO_GL={os.environ.get('MUJOCO_GL')} ({exc}). "
                "Install EGL (libegl1, libegl-mesa0) or OSMesa (libosmesa6) and set MUJOCO_GL=egl or osmesa."
            ) from None
        self._model: mujoco.MjModel | None = None
        self._ctx = None
        self._scene = None
        self._texture_crc = 0
        self._opt = mujoco.MjvOption()
        for g in range(len(self._opt.geomgroup)):
            self._opt.geomgroup[g] = 1 if g in VISUAL_GROUPS else 0
        self._cam = mujoco.MjvCamera()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._depth = np.empty((height, width), np.float32)

    def _bind(self, model: mujoco.MjModel) -> None:
        if model is self._model:
            return
        self._gl.make_current()
        if self._ctx is not None:
            self._ctx.free()
        if model.vis.global_.offwidth < self.width or model.vis.global_.offheight < self.height:
            raise BenchError("model offscreen buffer is smaller than the requested image")
        self._ctx = mujoco.MjrContext(_drawn_meshes_only(model), mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=_scene_room(model))
        self._model = model
        self._texture_crc = self._texture_checksum(model)  # the context holds the textures as they are now

    @staticmethod
    def _texture_checksum(model: mujoco.MjModel) -> int:
        return zlib.crc32(model.tex_data) if model.ntex else 0

    def _sync_textures(self, model: mujoco.MjModel) -> None:
        """Upload textures that changed since they were uploaded (bench.sim.appearance writes
        them per scene into a model the context already holds)."""
        crc = self._texture_checksum(model)
        if crc != self._texture_crc:
            for tex in range(model.ntex):
                mujoco.mjr_uploadTexture(model, self._ctx, tex)
            self._texture_crc = crc

    def render(self, model: mujoco.MjModel, data: mujoco.MjData, camera: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns rgb (H, W, 3) uint8, depth (H, W) float32 metres, geom id (H, W) int32 (-1: none)."""
        self._bind(model)
        self._gl.make_current()
        self._sync_textures(model)
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        scn = self._scene
        mujoco.mjv_updateScene(model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
        while scn.ngeom >= scn.maxgeom:  # full: MuJoCo dropped what did not fit; again with room for it
            scn = self._scene = mujoco.MjvScene(model, maxgeom=4 * scn.maxgeom)
            mujoco.mjv_updateScene(model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, scn)

        mujoco.mjr_render(self._rect, scn, self._ctx)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._ctx)
        rgb = np.flipud(self._rgb).copy()

        scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            mujoco.mjr_render(self._rect, scn, self._ctx)
            mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._ctx)
        finally:
            scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
            scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        depth = np.flipud(self._linear_depth(model)).astype(np.float32)
        # The segment id from its three bytes, one channel at a time (int32: ids are below 2**24),
        # so that no image-sized int64 array is allocated per render.
        seg = np.flipud(self._rgb)
        segid = seg[..., 0].astype(np.int32)
        segid |= seg[..., 1].astype(np.int32) << 8
        segid |= seg[..., 2].astype(np.int32) << 16
        lookup = np.full(scn.ngeom + 1, -1, np.int32)
        for i in range(scn.ngeom):
            g = scn.geoms[i]
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lookup[g.segid + 1] = g.objid
        geom_ids = lookup[np.clip(segid, 0, scn.ngeom)]
        return rgb, depth, geom_ids

    def _linear_depth(self, model: mujoco.MjModel) -> np.ndarray:
        # Reverse-Z depth buffer with ZEROFAR mapping: 1 at the near plane, 0 at the far plane,
        # so z = near * far / (near + d * (far - near)).
        near = float(model.vis.map.znear * model.stat.extent)
        far = float(model.vis.map.zfar * model.stat.extent)
        d = self._depth.astype(np.float64)
        return near * far / (near + d * (far - near))

    def close(self) -> None:
        if self._ctx is not None:
            self._gl.make_current()
            self._ctx.free()
            self._ctx = None
        self._gl.free()


def _drawn_meshes_only(model: mujoco.MjModel) -> mujoco.MjModel:
    """`model` as the render context needs it: a copy in which the meshes that only never-drawn
    geoms use (the collision hulls of group 3) are empty, so that the context does not upload them
    with their convex hulls (a YCB sphere's hull has 16,931 vertices: 28 MB of GL buffers here).
    Frames are the same to the byte: those geoms never enter the scene, whose geoms index the
    context's meshes by id, and every other mesh is uploaded as before. `model` itself when
    every mesh may be drawn. (A context keeps no reference to the model it was made from.)"""
    drawn = np.zeros(model.nmesh, bool)
    meshes = model.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    drawn[model.geom_dataid[meshes & (model.geom_group != HULL_GROUP)]] = True
    skipped = np.flatnonzero(~drawn & (model.mesh_facenum > 0))
    if skipped.size == 0:
        return model
    stripped = copy.copy(model)
    stripped.mesh_vertnum[skipped] = 0
    stripped.mesh_facenum[skipped] = 0
    stripped.mesh_graphadr[skipped] = -1  # no convex hull to upload either
    return stripped


def _scene_room(model: mujoco.MjModel) -> int:
    """Room for what a frame of `model` draws: its geoms and sites, with a margin (tendons, and
    what other flags add). A scene's size is what its allocation costs: 4,000 took 9 ms an object
    against 0.6 ms for 300; one that fills up is made larger and the frame drawn again."""
    return model.ngeom + model.nsite + 2 * model.ntendon + 64


_SHARED: dict[tuple[int, int], Renderer] = {}


def shared_renderer(width: int, height: int) -> Renderer:
    """The process-wide renderer for this image size (GL contexts are expensive)."""
    key = (width, height)
    if key not in _SHARED:
        _SHARED[key] = Renderer(width, height)
    return _SHARED[key]
