"""How a scene looks (SceneConfig.appearance): colours and textures, rendering only.

`plain`: each object one flat colour hashed from its id, on a beige table; the model has no
textures at all. `random`: the object and the table each get a colour and a texture pattern
drawn from the scene's seed, so an RGB policy can be checked for relying on either. The
textures are procedural (flat, checker, stripes, blotches, dots, in two colours) and written
into the model's texture memory per scene; bench.sim.render uploads them when they change.
No physical number depends on the appearance.
"""

from __future__ import annotations

import colorsys
from typing import TYPE_CHECKING

import numpy as np

from bench.errors import BenchError

if TYPE_CHECKING:
    import mujoco

    from bench.sim.scene import Scene

# mujoco and cv2 are imported where they are used: the command line reads APPEARANCES before
# MuJoCo picks its GL backend (bench.cli._check_gl).

TABLE_RGBA = (0.55, 0.5, 0.45, 1.0)
APPEARANCES = ("plain", "random")
PATTERNS = ("flat", "checker", "stripes", "blotches", "dots")

OBJECT_TEXTURE, TABLE_TEXTURE = "appearance_object", "appearance_table"
_OBJECT_FACE_PX = 128  # a cube texture: six faces, mapped over the mesh's extent without UVs
_TABLE_PX = 256
_TABLE_TILE_M = 0.25  # one table texture tile spans this many metres (texuniform)


def add_appearance_assets(spec: mujoco.MjSpec, appearance: str, object_geom: str, table_geom: str) -> None:
    """Textures and materials that `random` fills per scene; `plain` adds nothing, so its
    models are what they were before textures existed."""
    import mujoco

    _check(appearance)
    if appearance == "plain":
        return
    for name, kind, px in ((OBJECT_TEXTURE, mujoco.mjtTexture.mjTEXTURE_CUBE, _OBJECT_FACE_PX),
                           (TABLE_TEXTURE, mujoco.mjtTexture.mjTEXTURE_2D, _TABLE_PX)):
        tex = spec.add_texture(name=name, type=kind, width=px, height=px, nchannel=3)
        tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_FLAT  # allocates the memory; apply_appearance fills it
        tex.rgb1 = [1.0, 1.0, 1.0]
        mat = spec.add_material(name=name)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
        if kind == mujoco.mjtTexture.mjTEXTURE_2D:
            mat.texuniform = True
            mat.texrepeat = [1.0 / _TABLE_TILE_M, 1.0 / _TABLE_TILE_M]
    spec.geom(object_geom).material = OBJECT_TEXTURE
    spec.geom(table_geom).material = TABLE_TEXTURE


def apply_appearance(model: mujoco.MjModel, scene: Scene) -> None:
    """Set the object's and the table's look for this scene (the model is shared across scenes)."""
    import mujoco

    _check(scene.config.appearance)
    obj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "object_visual")
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    if scene.config.appearance == "plain":
        model.geom_rgba[obj] = scene.obj.rgba
        model.geom_rgba[table] = TABLE_RGBA
        return
    rng = np.random.default_rng([scene.seed, 0xC010])
    # The texture carries the colours; white geoms leave them as drawn.
    model.geom_rgba[obj] = model.geom_rgba[table] = (1.0, 1.0, 1.0, 1.0)
    obj_colours = (_colour(rng, (0.2, 1.0), (0.25, 1.0)), _colour(rng, (0.2, 1.0), (0.25, 1.0)))
    table_colours = (_colour(rng, (0.0, 0.6), (0.2, 0.95)), _colour(rng, (0.0, 0.6), (0.2, 0.95)))
    faces = _pattern(rng, _OBJECT_FACE_PX, obj_colours)
    _write_texture(model, OBJECT_TEXTURE, np.concatenate([faces] * 6, axis=0))  # the same pattern on each face
    _write_texture(model, TABLE_TEXTURE, _pattern(rng, _TABLE_PX, table_colours))


def _check(appearance: str) -> None:
    if appearance not in APPEARANCES:
        raise BenchError(f"unknown appearance {appearance!r}: choose from {', '.join(APPEARANCES)}")


def _colour(rng: np.random.Generator, saturation: tuple[float, float], value: tuple[float, float]) -> np.ndarray:
    return np.asarray(colorsys.hsv_to_rgb(rng.uniform(), rng.uniform(*saturation), rng.uniform(*value)))


def _pattern(rng: np.random.Generator, px: int, colours: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """A px x px x 3 uint8 image: one of PATTERNS in the two colours, its scale and direction
    drawn. Every pattern is periodic over the image (whole numbers of cells and waves), so the
    tiled table shows no seams."""
    kind = PATTERNS[int(rng.integers(len(PATTERNS)))]
    yy, xx = np.mgrid[0:px, 0:px].astype(np.float64) / px  # one period = 1
    if kind == "flat":
        weight = np.zeros((px, px))
    elif kind == "checker":
        cells = int(rng.integers(2, 9))
        weight = ((np.floor(xx * 2 * cells) + np.floor(yy * 2 * cells)) % 2).astype(np.float64)
    elif kind == "stripes":
        kx, ky = _wave_number(rng, 2, 10)
        weight = (np.sin(2 * np.pi * (kx * xx + ky * yy)) > 0).astype(np.float64)
    elif kind == "blotches":  # a few smooth waves summed
        total = np.zeros((px, px))
        for _ in range(4):
            kx, ky = _wave_number(rng, 1, 4)
            total += np.sin(2 * np.pi * (kx * xx + ky * yy) + rng.uniform(0, 2 * np.pi))
        weight = (total - total.min()) / max(float(np.ptp(total)), 1e-9)
    else:  # dots
        cells = int(rng.integers(3, 9))
        cx, cy = (xx * cells) % 1 - 0.5, (yy * cells) % 1 - 0.5
        weight = (np.hypot(cx, cy) < rng.uniform(0.15, 0.4)).astype(np.float64)
    image = colours[0] * (1 - weight[..., None]) + colours[1] * weight[..., None]
    return np.round(image * 255).astype(np.uint8)


def _wave_number(rng: np.random.Generator, low: int, high: int) -> tuple[int, int]:
    """Whole waves across the image in x and y, not both zero: a direction and a frequency."""
    while True:
        kx, ky = (int(k) for k in rng.integers(-high, high + 1, size=2))
        if low <= np.hypot(kx, ky) <= high:
            return kx, ky


def _write_texture(model: mujoco.MjModel, name: str, image: np.ndarray) -> None:
    import mujoco

    tex = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, name)
    adr, size = int(model.tex_adr[tex]), image.size
    assert image.shape == (model.tex_height[tex], model.tex_width[tex], 3), (name, image.shape)
    model.tex_data[adr:adr + size] = image.reshape(-1)
