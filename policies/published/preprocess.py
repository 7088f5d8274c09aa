"""The authors' preprocessing and decoding of a published rectangle network, as options.

Defaults are what the authors' evaluation code does (GR-ConvNet: skumra/robotic-grasping's
`utils/data` and `utils/dataset_processing`; GG-CNN: dougsm/ggcnn's, which it derives from):
- view: `crop` takes the centred input-size square of the image at its own scale (Cornell's
  evaluation: a 224 px crop of the 640 x 480 image); `resize` scales the whole image to the
  input size (Jacquard's: 1024 -> 224 or 300).
- depth: minus its mean, clipped to [-1, 1] (metres); RGB: /255 minus its mean over the image.
- channels: depth first, then R, G, B (their `np.concatenate((depth, rgb))`).
- decoding: Gaussian smoothing (sigma 2 on quality and angle, 1 on width), local maxima at
  least 20 px apart above 0.2, width x `width_scale`.
- width scale: their decoders multiply the width map by 150 px. Their training targets differ
  between versions of the GR-ConvNet code: width/150 (clipped at 150 px) at one commit, width
  divided by half the input size (112 px at 224) at another, decoded x150 all the same, so a network
  trained the second way decodes openings 150/112 times too wide. A checkpoint does not say which,
  so 150 (their evaluation's) is the default and `width_scale=112` the option (README).
- jaw of the returned rectangle: half its opening, as their `detect_grasps` sets it
  (`jaw=half_opening`); `jaw=run` returns the run's jaw instead.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

import cv2
import numpy as np

from bench.errors import BenchError
from policies.rectangle.maps import RectDecodeConfig


@dataclass(frozen=True)
class Processing:
    input_size: int = 224
    view: str = "crop"  # crop | resize
    depth_norm: str = "mean_clip"  # mean_clip | none
    rgb_norm: str = "mean"  # mean (/255 - mean) | none (/255)
    width_scale: float = 150.0  # input px per unit of the width map
    jaw: str = "half_opening"  # half_opening | run
    # the published post-processing's smoothing and peak settings (the same as graspbench's own decoder's)
    decode: RectDecodeConfig = field(default_factory=RectDecodeConfig)

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(doc: dict) -> Processing:
        return Processing(**{**doc, "decode": RectDecodeConfig(**doc.get("decode", {}))})

    def with_options(self, options: dict[str, str]) -> Processing:
        """These settings with `--policy-opt KEY=VALUE` overrides (of this or of `decode`), typed as declared."""
        known = {f.name: f.type for f in fields(self) if f.name != "decode"}
        known_decode = {f.name: f.type for f in fields(RectDecodeConfig)}
        changes, decode_changes = {}, {}
        for key, value in options.items():
            if key not in known and key not in known_decode:
                raise BenchError(f"unknown processing option {key!r} (known: {', '.join([*known, *known_decode])})")
            kind = {"int": int, "float": float, "str": str}[str(known.get(key) or known_decode[key])]
            (changes if key in known else decode_changes)[key] = kind(value)
        out = replace(self, decode=replace(self.decode, **decode_changes), **changes)
        for key, allowed in (("view", ("crop", "resize")), ("depth_norm", ("mean_clip", "none")),
                             ("rgb_norm", ("mean", "none")), ("jaw", ("half_opening", "run"))):
            if getattr(out, key) not in allowed:
                raise BenchError(f"processing option {key} must be one of {', '.join(allowed)}, got {getattr(out, key)!r}")
        return out


DEFAULT_PROCESSING: dict[str, Processing] = {
    "grconvnet": Processing(input_size=224, view="crop"),
    "ggcnn": Processing(input_size=300, view="crop"),
    "ggcnn2": Processing(input_size=300, view="crop"),
}


def view_matrix(shape: tuple[int, int], p: Processing) -> np.ndarray:
    """2x3 affine from image pixels to input pixels: the centred square crop, or the resize."""
    h, w = shape
    s = p.input_size / min(h, w) if p.view == "resize" else 1.0
    c_src = np.array([(w - 1) / 2, (h - 1) / 2])
    c_in = np.array([(p.input_size - 1) / 2] * 2)
    return np.hstack([np.eye(2) * s, (c_in - s * c_src)[:, None]])


def network_input(rgb: np.ndarray | None, depth: np.ndarray, p: Processing, channels: int) -> np.ndarray:
    """(channels, size, size) float32 as the authors feed it: depth, then R, G, B."""
    M = view_matrix(depth.shape, p)
    size = (p.input_size, p.input_size)
    d = cv2.warpAffine(depth.astype(np.float32), M, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if p.depth_norm == "mean_clip":
        d = np.clip(d - d.mean(), -1.0, 1.0)
    chans = [d]
    if channels == 4:
        if rgb is None:
            raise BenchError("this network takes RGB-D input; the observation has no RGB")
        c = cv2.warpAffine(rgb, M, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float32) / 255
        if p.rgb_norm == "mean":
            c -= c.mean()
        chans += [c[..., 0], c[..., 1], c[..., 2]]
    elif channels != 1:
        raise BenchError(f"a published network with {channels} input channels (1: depth, 4: RGB-D)")
    return np.stack(chans).astype(np.float32)


def decode(quality: np.ndarray, cos2: np.ndarray, sin2: np.ndarray, width: np.ndarray, p: Processing) -> list[tuple]:
    """(x, y, theta_deg, opening_px, score) in input pixels, best first, decoded as the
    authors' post-processing does: the angle map atan2(sin, cos) / 2 is smoothed itself (not
    its sine and cosine), width x width_scale, peaks at least min_distance_px apart and from
    the border (skimage's peak_local_max defaults) above the threshold. Their angle turns
    counter-clockwise on screen; graspbench's theta turns clockwise (bench.grasp), so it is
    negated here."""
    def smooth(m: np.ndarray, sigma: float) -> np.ndarray:
        m = m.astype(np.float32)
        return cv2.GaussianBlur(m, (0, 0), sigmaX=sigma, borderType=cv2.BORDER_REFLECT) if sigma > 0 else m

    d = p.decode
    q = smooth(quality, d.quality_sigma)
    angle = smooth(0.5 * np.arctan2(sin2, cos2), d.angle_sigma)
    wd = smooth(width * p.width_scale, d.width_sigma)
    k, b = 2 * d.min_distance_px + 1, d.min_distance_px
    peaks = (q == cv2.dilate(q, np.ones((k, k), np.uint8))) & (q > d.threshold)
    peaks[:b], peaks[-b:], peaks[:, :b], peaks[:, -b:] = False, False, False, False
    ys, xs = np.nonzero(peaks)
    order = np.argsort(-q[ys, xs], kind="stable")[: d.max_grasps]
    return [(float(xs[i]), float(ys[i]), -float(np.degrees(angle[ys[i], xs[i]])), float(wd[ys[i], xs[i]]),
             float(q[ys[i], xs[i]])) for i in order]
