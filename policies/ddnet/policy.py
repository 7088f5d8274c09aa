"""The `ddnet` policy: the shipped (or given) weights, the view transform, Algorithm 1."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from bench.camera import MAX_OPENING_M  # the stroke: no finger setting straddles a wider grasp
from bench.errors import BenchError
from bench.grasp import DoubleDot
from bench.policy import PolicyInput
from policies.common import metres_to_px
from policies.ddnet.decode import DecodeConfig, decode
from policies.ddnet.model import STRIDE, DDNetModel, ModelConfig
from policies.training.views import apply_points, invert, network_input, scale_of, view_matrix
from policies.training.weights import load_state, read_config, weights_folder, weights_info

SHIPPED_WEIGHTS = Path(__file__).parent / "weights"


class DDNet:
    """Options (`--policy-opt KEY=VALUE`): weights (a folder from `bench train ddnet`;
    default: the shipped ones), orientation_matching, centre_matching, top_k,
    orientation_threshold_deg, min_centre_score, fallback (on by default: when the matching
    leaves no pair, answer the best orientation-matched pairs, else the best pairs, rather than
    nothing; policies.ddnet.decode; `ddnet-strict` is the paper's grouping without it),
    threads (torch CPU threads, 0: leave as is)."""

    shipped = SHIPPED_WEIGHTS  # where `bench train ddnet --install` puts the weights

    def __init__(self, weights: str = "", orientation_matching: bool = True, centre_matching: bool = True,
                 top_k: int = 70, orientation_threshold_deg: float = 30.0, min_centre_score: float = 0.1,
                 fallback: bool = True, threads: int = 0) -> None:
        folder = weights_folder(weights, self.shipped, "ddnet")
        config = read_config(folder)
        try:
            self.model_cfg = ModelConfig(**config["model"])
            decode_cfg = DecodeConfig(**config.get("decode", {}))
        except (KeyError, TypeError) as exc:
            raise BenchError(f"{folder}/config.json: not a DD-Net config ({exc})") from None
        self.decode_cfg = replace(decode_cfg, orientation_matching=orientation_matching,
                                  centre_matching=centre_matching, top_k=top_k,
                                  orientation_threshold_deg=orientation_threshold_deg,
                                  min_centre_score=min_centre_score, fallback=fallback)
        if threads:
            torch.set_num_threads(threads)
        self.model = DDNetModel(self.model_cfg)
        load_state(folder, self.model)
        self.model.eval()
        self.folder = folder
        self.last_timing: dict[str, float] = {}

    def describe(self) -> dict:
        """Which weights planned (recorded in summary.json): their hash and training record."""
        import json

        info = {**weights_info(self.folder),
                "decode": {k: getattr(self.decode_cfg, k) for k in self.decode_cfg.__dataclass_fields__}}
        record = self.folder / "training.json"
        if record.is_file():
            r = json.loads(record.read_text())
            info["training"] = {"dataset_command": r.get("dataset", {}).get("command"),
                                "best_epoch": r.get("best_epoch"), "git_commit": r.get("git_commit")}
        return info

    def plan(self, obs: PolicyInput) -> list[DoubleDot]:
        return self.plan_batch([obs])[0]

    def plan_batch(self, inputs: list[PolicyInput], seeds: list | None = None) -> list[list[DoubleDot]]:
        """Several observations in one forward pass (bench run --shared-planner: a GPU serving
        every worker); `seeds` are unused, DD-Net being deterministic."""
        t0 = time.perf_counter()
        size = self.model_cfg.input_size
        views = [view_matrix(obs.depth.shape, size) for obs in inputs]
        x = torch.from_numpy(np.stack([network_input(o.rgb, o.depth, M, size, self.model_cfg.input_mode)
                                       for o, M in zip(inputs, views)]))
        with torch.inference_mode():
            out = self.model(x)
        t1 = time.perf_counter()
        plans = []
        for i, (obs, M) in enumerate(zip(inputs, views)):
            max_px = metres_to_px(MAX_OPENING_M, obs) * scale_of(M)
            pairs = decode({k: v[i:i + 1] for k, v in out.items()}, STRIDE, max_px, self.decode_cfg)
            Minv = invert(M)
            p1, p2 = apply_points(Minv, pairs.p1), apply_points(Minv, pairs.p2)
            plans.append([DoubleDot((float(a[0]), float(a[1])), (float(b[0]), float(b[1])), float(s))
                          for a, b, s in zip(p1, p2, pairs.score)])
        self.last_timing = {"network_s": t1 - t0, "grouping_s": time.perf_counter() - t1}
        return plans
