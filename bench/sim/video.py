"""Short MP4s of trials from the scene's side camera (`bench run --video failures|all`),
written with imageio's ffmpeg plugin (imageio-ffmpeg ships its own ffmpeg binary).

A recorder is attached to a TrialEnv as its `on_step` hook and keeps a frame every 1/fps s
of simulated time; the run keeps the clip or drops it once the outcome is known."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.cache import write_atomic
from bench.sim.render import shared_renderer
from bench.sim.scene import SIDE_CAMERA

VIDEO_MODES = ("none", "failures", "all")


class TrialVideo:
    def __init__(self, fps: int = 25, width: int = 320, height: int = 240) -> None:
        self.fps = fps
        self.renderer = shared_renderer(width, height)
        self.frames: list[np.ndarray] = []
        self._next_t = 0.0

    def start(self, env) -> None:
        self.frames, self._next_t = [], env.sim_time
        self.capture(env)

    def capture(self, env) -> None:
        self.frames.append(self.renderer.render(env.model, env.data, SIDE_CAMERA)[0])
        self._next_t = env.sim_time + 1.0 / self.fps

    def __call__(self, env) -> None:  # the TrialEnv.on_step hook
        if env.sim_time >= self._next_t:
            self.capture(env)

    def write(self, path: Path) -> Path:
        import imageio.v2 as imageio

        def encode(tmp: Path) -> None:
            # macro_block_size 8: 320 x 240 is a multiple, so ffmpeg does not resize the frames
            with imageio.get_writer(tmp, fps=self.fps, codec="libx264", quality=6, macro_block_size=8,
                                    ffmpeg_log_level="error") as writer:
                for frame in self.frames:
                    writer.append_data(frame)

        write_atomic(path, encode)  # a killed worker leaves no half clip
        return path
