"""The cross-entropy method over grasps, with Dex-Net 2.0's settings (gqcnn's
CrossEntropyRobustGraspingPolicy): 250 initial antipodal samples, then 3 iterations that
keep the best 25% (the elite), fit a Gaussian mixture to them (0.4 components per elite
grasp, covariance regularisation 0.01) and draw 50 new grasps from it. Grasps are feature
vectors (contact 1 x, y, contact 2 x, y[, depth]), as gqcnn's are (its grasps' feature_vec).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture


@dataclass(frozen=True)
class CEMConfig:
    initial_samples: int = 250
    samples_per_iteration: int = 50
    iterations: int = 3
    elite_fraction: float = 0.25
    components_per_elite: float = 0.4
    covariance_regularisation: float = 0.01


def cross_entropy_search(initial: np.ndarray, score: Callable[[np.ndarray], np.ndarray],
                         valid: Callable[[np.ndarray], np.ndarray], rng: np.random.Generator,
                         cfg: CEMConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Maximise `score` over feature vectors, starting from `initial` (N, D). `valid(X)` says
    which sampled vectors are executable grasps. Returns every scored vector and its score,
    best first (the last iteration's samples compete with everything scored before)."""
    cfg = cfg or CEMConfig()
    X = initial
    S = score(X)
    seen_X, seen_S = [X], [S]
    for _ in range(cfg.iterations):
        if len(X) == 0:
            break
        n_elite = max(2, int(math.ceil(cfg.elite_fraction * len(X))))
        elite = X[np.argsort(-S, kind="stable")[:n_elite]]
        if len(elite) < 2:  # a mixture needs two points
            break
        k = max(1, min(len(elite), int(math.ceil(cfg.components_per_elite * n_elite))))
        gmm = GaussianMixture(n_components=k, reg_covar=cfg.covariance_regularisation,
                              random_state=int(rng.integers(2**31 - 1)))
        with warnings.catch_warnings():  # a few near-identical elite grasps: the fit still serves
            warnings.simplefilter("ignore", ConvergenceWarning)
            gmm.fit(elite)
        draws, _ = gmm.sample(cfg.samples_per_iteration * 4)  # oversample, keep the valid ones
        draws = draws[valid(draws)][: cfg.samples_per_iteration]
        if len(draws) == 0:
            break
        X, S = draws, score(draws)
        seen_X.append(X)
        seen_S.append(S)
    all_X, all_S = np.concatenate(seen_X), np.concatenate(seen_S)
    order = np.argsort(-all_S, kind="stable")
    return all_X[order], all_S[order]
