"""`make graded-results`' tables: graded runs of several policies on the same scenes.

    python -m bench.measure.graded RUN [RUN ...] --pair A B [--out results/baselines/graded]

From `bench run --repeats K --friction-grade` folders of the same scenes it writes
OUT/graded.md and OUT/graded.json:
- per policy: the one-shot rate, the mean success probability (bootstrap interval) and the
  friction AP, and whether the three rankings agree;
- the intraclass correlation of the repeats' outcomes (how much of a scene's outcome is the
  scene's, not the perturbation's) and the correlation of two policies' success
  probabilities across scenes: the two numbers bench.graded_stats' model needs;
- the model's power table for 87% against 92% at the measured numbers;
- measured on a real pair (`--pair`): the scenes needed for 80% power at alpha 0.05, found
  by resampling the pair's scenes, with the one-shot verdict, one perturbed execution
  (K = 1) and all K. The test is the paired z on the mean difference, the normal form of the
  sign-flip test, for every K alike.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy.stats import norm, spearmanr

from bench.graded_stats import intraclass_correlation, power_table
from bench.results.compare import trial_key
from bench.results.runs import open_run
from bench.results.summary import summarize


def _scene_table(folder: Path) -> tuple[str, dict, dict]:
    """policy, summary, and per scene key: (one-shot success, [repeat outcomes])."""
    run = open_run(folder)
    rows = {trial_key(t): (bool(t["success"]), [bool(r["success"]) for r in t["repeats"]])
            for t in run.trials if "repeats" in t and t.get("reason") != "crashed"}
    if not rows:
        raise SystemExit(f"{folder}: not a graded run (bench run --repeats K)")
    return run.policy, summarize(run.trials, {"config": run.config}), rows


def _power(d: np.ndarray, n: int, draws: int, rng: np.random.Generator, alpha: float) -> float:
    """Share of `draws` resamples of n scenes whose paired z test on d rejects."""
    idx = rng.integers(0, d.size, (draws, n))
    s = d[idx]
    mean, sd = s.mean(axis=1), s.std(axis=1, ddof=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0, mean / (sd / math.sqrt(n)), 0.0)
    return float(np.mean(np.abs(z) >= norm.ppf(1 - alpha / 2)))


def scenes_for_power(d: np.ndarray, power: float = 0.8, alpha: float = 0.05, draws: int = 2000,
                     seed: int = 0) -> int:
    """The fewest scenes (to within 2%) whose resampled studies reach `power`."""
    if abs(d.mean()) < 1e-12:
        raise ValueError("no difference between the pair on these scenes")
    lo, hi = 5, 5
    while _power(d, hi, draws, np.random.default_rng([seed, hi]), alpha) < power:
        lo, hi = hi, hi * 2
    while hi - lo > max(1, lo // 50):
        mid = (lo + hi) // 2
        if _power(d, mid, draws, np.random.default_rng([seed, mid]), alpha) >= power:
            hi = mid
        else:
            lo = mid
    return hi


def _ranks(values: dict[str, float]) -> list[str]:
    return sorted(values, key=lambda p: -values[p])


def measure(folders: list[Path], pair: tuple[str, str], sims: int = 400) -> dict:
    runs = {}
    for f in folders:
        policy, summary, rows = _scene_table(f)
        runs[policy] = {"folder": str(f), "summary": summary, "rows": rows}
    keys = sorted(set.intersection(*(set(r["rows"]) for r in runs.values())))
    table = []
    for policy, r in runs.items():
        s = r["summary"]
        table.append({"policy": policy, "trials": s["trials"], "one_shot": s["success_rate"], "ci95": s["ci95"],
                      "success_probability": s["graded"]["success_probability"], "p_ci95": s["graded"]["ci95"],
                      "friction_ap": s.get("friction_grade", {}).get("ap"),
                      "friction_curve": s.get("friction_grade", {}).get("success_rate")})
    by = {m: _ranks({t["policy"]: t[m] for t in table if t[m] is not None})
          for m in ("one_shot", "success_probability", "friction_ap")}
    outcomes = np.array([r["rows"][k][1] for r in runs.values() for k in keys], float)
    icc = intraclass_correlation(outcomes)
    a, b = runs[pair[0]]["rows"], runs[pair[1]]["rows"]
    prob = {p: np.array([np.mean(runs[p]["rows"][k][1]) for k in keys]) for p in pair}
    rho_s = float(spearmanr(prob[pair[0]], prob[pair[1]]).statistic)
    rho = 2 * math.sin(math.pi * rho_s / 6)  # Spearman's to a Gaussian copula's correlation
    diffs = {"one_shot": np.array([a[k][0] - b[k][0] for k in keys], float),
             "one_perturbed_execution": np.array([a[k][1][0] - b[k][1][0] for k in keys], float),
             "all_repeats": prob[pair[0]] - prob[pair[1]]}
    needed = {}
    for name, d in diffs.items():
        try:
            needed[name] = scenes_for_power(d)
        except ValueError as exc:
            needed[name] = str(exc)
    repeats = len(next(iter(a.values()))[1])
    doc = {"scenes": len(keys), "repeats": repeats, "table": table, "rankings": by,
           "rankings_agree": len({tuple(v) for v in by.values()}) == 1,
           "intraclass_correlation": round(icc, 4), "pair": list(pair),
           "pair_spearman": round(rho_s, 4), "pair_rho": round(rho, 4),
           "pair_mean_differences": {k: round(float(v.mean()), 4) for k, v in diffs.items()},
           "pair_scenes_needed": needed}
    doc["power_table"] = power_table(0.87, 0.92, (round(icc, 2), 0.7, 0.5, 0.3), round(rho, 2), sims=sims)
    return doc


def markdown(doc: dict) -> str:
    k = doc["repeats"]
    lines = [f"Graded verdicts on the same {doc['scenes']} scenes (K = {k} perturbed repeats, friction graded):", "",
             "| policy | one-shot | success probability (K = %d) | friction AP |" % k, "|---|---|---|---|"]
    for t in doc["table"]:
        ap = "-" if t["friction_ap"] is None else f"{100 * t['friction_ap']:.1f}%"
        lines.append(f"| {t['policy']} | {100 * t['one_shot']:.1f}% ({100 * t['ci95'][0]:.1f}-{100 * t['ci95'][1]:.1f}) | "
                     f"{100 * t['success_probability']:.1f}% ({100 * t['p_ci95'][0]:.1f}-{100 * t['p_ci95'][1]:.1f}) | "
                     f"{ap} |")
    lines += ["", "Rankings: " + "; ".join(f"{m}: {' > '.join(v)}" for m, v in doc["rankings"].items())
              + (" (they agree)" if doc["rankings_agree"] else " (they differ)"), "",
              (f"Intraclass correlation of the repeats' outcomes: {doc['intraclass_correlation']:.2f}. "
              f"{doc['pair'][0]} against {doc['pair'][1]}: Spearman {doc['pair_spearman']:.2f} across scenes "
              f"(copula rho {doc['pair_rho']:.2f})."), "",
              (f"Scenes needed to separate {doc['pair'][0]} from {doc['pair'][1]} (80% power, alpha 0.05, "
              "resampling these scenes):"), "", "| verdict per scene | mean difference | scenes needed |", "|---|---|---|"]
    labels = {"one_shot": "one-shot (nominal)", "one_perturbed_execution": "K = 1 (one perturbed execution)",
              "all_repeats": f"K = {k} (success probability)"}
    for name, label in labels.items():
        lines.append(f"| {label} | {100 * doc['pair_mean_differences'][name]:+.1f} pts | "
                     f"{doc['pair_scenes_needed'][name]} |")
    lines += ["", doc["power_table"], ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--pair", nargs=2, required=True, metavar=("A", "B"), help="two of the runs' policies")
    ap.add_argument("--sims", type=int, default=400)
    ap.add_argument("--out", type=Path, default=Path("results/baselines/graded"))
    args = ap.parse_args()
    doc = measure(args.runs, tuple(args.pair), args.sims)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "graded.json").write_text(json.dumps(doc, indent=1) + "\n")
    md = markdown(doc)
    (args.out / "graded.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
