"""`bench gate RUN_DIR --baseline BASELINE`: fail (exit 1) when a run's success rate is
significantly below a baseline's, for a CI that must catch grasping regressions.

The baseline is a run folder, its trials.jsonl, or a baseline file that `bench gate
--write-baseline FILE RUN_DIR` wrote (the run's per-trial outcomes and config, a few KB, to
commit). Two tests, both one-sided (only a drop fails; an improvement passes):
- **Same scenes** (every trial of the run pairs with one of the baseline on object, pose and
  scene seed, and the reverse): the exact McNemar test on the discordant pairs. Under "no
  change" each of the d discordant scenes is a fair coin, so with w scenes only the run solves,
  p = P(Binomial(d, 1/2) <= w). Scenes both solve or both fail say nothing.
- **Different scenes** (another seed, object set or pose count): Fisher's exact test on the
  two 2x2 counts, one-sided (scipy's `fisher_exact(alternative="less")`).

It does not flap: a deterministic rerun of the same policy on the same scenes has no
discordant pair, so p = 1; and the default alpha is 0.01, so a policy rerun on fresh scenes
fails the unpaired gate about once in a hundred runs, not once in twenty.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from scipy.stats import binom, fisher_exact

from bench.errors import BenchError
from bench.graded_stats import sign_flip_test
from bench.results.clutter import gate_rows, is_clutter_run
from bench.results.compare import Key, outcomes_by_scene, probabilities_by_scene, without_crashed
from bench.results.runs import CONFIG_FILE, format_rate, open_run, read_json, read_trials
from bench.stats import wilson_interval

BASELINE_FORMAT = "graspbench-baseline/1"
DEFAULT_ALPHA = 0.01
# Config parts that define what a trial is (robot, mask, scene physics and camera, every trial
# setting); a gate across different values is refused, because a "drop" would then be the
# harness's doing, not the policy's. Keys only one side has (a newer graspbench) are ignored.
TRIAL_KEYS = ("robot", "allow_mask", "units", "scene", "trial", "clutter")
# Two graded runs of the same scenes (both with success probabilities): the run fails when its
# per-scene probabilities are significantly below the baseline's (bench.graded_stats).
GRADED_TEST = "paired sign-flip on success probability, one-sided"


@dataclass(frozen=True)
class Outcomes:
    """Per-trial outcomes of a run or a baseline, keyed by (object, pose, scene_seed)."""

    source: str
    policy: str
    success: dict[Key, bool]
    config: dict
    crashed: frozenset[Key] = frozenset()  # scenes whose unit crashed (with --allow-crashed): no outcome
    probability: dict[Key, float] = field(default_factory=dict)  # graded runs: success_probability; else {}

    @property
    def successes(self) -> int:
        return sum(self.success.values())

    @property
    def trials(self) -> int:
        return len(self.success)


def _outcomes_from_rows(rows: list[dict], source: str, config: dict, allow_crashed: bool = False) -> Outcomes:
    rows, crashed = without_crashed(rows, source, allow_crashed)
    success = outcomes_by_scene(rows, source)
    if not success:
        raise BenchError(f"{source}: no trials")
    policy = str(config.get("policy") or rows[0].get("policy", "?"))
    return Outcomes(source, policy, success, config, frozenset(crashed), probabilities_by_scene(rows))


def read_outcomes(path: Path, allow_crashed: bool = False) -> Outcomes:
    """A run folder, a trials.jsonl, or a baseline file (BASELINE_FORMAT). A run with
    crashed units is refused unless `allow_crashed` (their scenes are then left out)."""
    path = Path(path)
    if path.is_dir() and is_clutter_run(path):
        return _outcomes_from_rows(gate_rows(path), str(path), read_json(path / CONFIG_FILE), allow_crashed)
    if path.is_dir():
        run = open_run(path)
        return _outcomes_from_rows(run.trials, str(path), run.config, allow_crashed)
    if not path.is_file():
        raise BenchError(f"{path}: no such run folder or baseline file")
    if path.suffix == ".jsonl":
        config_path = path.parent / CONFIG_FILE
        config = read_json(config_path) if config_path.is_file() else {}
        return _outcomes_from_rows(read_trials(path, keep_skipped=False), str(path), config, allow_crashed)
    doc = read_json(path)
    if doc.get("format") != BASELINE_FORMAT:
        raise BenchError(f"{path}: not a graspbench baseline (expected \"format\": \"{BASELINE_FORMAT}\"; "
                         "write one with `bench gate --write-baseline FILE RUN_DIR`)")
    # [object, pose, scene_seed, success] and, from a graded run, its success_probability
    rows = [dict(zip(("object", "pose", "scene_seed", "success", "success_probability"), t))
            for t in doc.get("trials", [])]
    return _outcomes_from_rows(rows, str(path), doc.get("config", {}))


def write_baseline(run: Path, out: Path) -> dict:
    """The run's outcomes as a small, committable baseline file (sorted, so diffs are
    readable). A run with crashed units is refused: a baseline must hold every scene."""
    o = read_outcomes(run)
    doc = {"format": BASELINE_FORMAT, "policy": o.policy, "source": str(run), "successes": o.successes,
           "trials_count": o.trials, "config": o.config,
           "trials": [[*key, ok, o.probability[key]] if o.probability else [*key, ok]
                      for key, ok in sorted(o.success.items())]}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=None, separators=(",", ":")).replace("],[", "],\n[") + "\n")
    return doc


@dataclass(frozen=True)
class Verdict:
    passed: bool
    test: str  # "paired exact McNemar, one-sided" | "Fisher exact, one-sided" | GRADED_TEST
    p_value: float
    alpha: float
    run_successes: int
    run_trials: int
    baseline_successes: int
    baseline_trials: int
    run_only: int = 0  # paired: scenes only the run solved
    baseline_only: int = 0  # paired: scenes only the baseline solved

    def to_dict(self) -> dict:
        return asdict(self)


def _leaves(d: object, prefix: str = "") -> dict[str, object]:
    if isinstance(d, dict):
        out: dict[str, object] = {}
        for k, v in d.items():
            out.update(_leaves(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: d}


def _config_clash(run: Outcomes, base: Outcomes) -> list[tuple[str, object, object]]:
    a = _leaves({k: run.config[k] for k in TRIAL_KEYS if k in run.config})
    b = _leaves({k: base.config[k] for k in TRIAL_KEYS if k in base.config})
    return [(k, a[k], b[k]) for k in sorted(a.keys() & b.keys()) if a[k] != b[k]]


def gate(run: Outcomes, base: Outcomes, alpha: float = DEFAULT_ALPHA) -> Verdict:
    """Pass unless the run's success is significantly (one-sided, at alpha) below the baseline's."""
    if not 0.0 < alpha < 1.0:
        raise BenchError(f"alpha must be in (0, 1), got {alpha}")
    if (run.config.get("clutter") is None) != (base.config.get("clutter") is None):
        clutter, single = (run, base) if run.config.get("clutter") is not None else (base, run)
        raise BenchError(f"{clutter.source} is a clutter run and {single.source} a single-object run: their scenes "
                         "differ, so they cannot be paired")
    clash = _config_clash(run, base)
    if clash:
        diffs = ", ".join(f"{k}: {x!r} vs {y!r}" for k, x, y in clash)
        raise BenchError(f"{run.source} and {base.source} were run under different trial settings ({diffs}); "
                         "a gate between them would measure the settings, not the policy")
    if run.crashed or base.crashed:  # --allow-crashed: a scene without an outcome on one side is out of both
        gone = run.crashed | base.crashed
        def kept(o: Outcomes) -> Outcomes:
            return Outcomes(o.source, o.policy, {k: v for k, v in o.success.items() if k not in gone}, o.config,
                            probability={k: v for k, v in o.probability.items() if k not in gone})
        run, base = kept(run), kept(base)
    counts = dict(run_successes=run.successes, run_trials=run.trials, baseline_successes=base.successes,
                  baseline_trials=base.trials)
    if run.success.keys() == base.success.keys() and run.probability and base.probability:
        diffs = [run.probability[k] - base.probability[k] for k in run.success]
        p = sign_flip_test(diffs, alternative="less")
        return Verdict(p >= alpha, GRADED_TEST, p, alpha, run_only=sum(d > 0 for d in diffs),
                       baseline_only=sum(d < 0 for d in diffs), **counts)
    if run.success.keys() == base.success.keys():
        w = sum(run.success[k] and not base.success[k] for k in run.success)
        b = sum(base.success[k] and not run.success[k] for k in run.success)
        p = float(binom.cdf(w, w + b, 0.5)) if w + b else 1.0
        return Verdict(p >= alpha, "paired exact McNemar, one-sided", p, alpha, run_only=w, baseline_only=b, **counts)
    table = [[run.successes, run.trials - run.successes], [base.successes, base.trials - base.successes]]
    p = float(fisher_exact(table, alternative="less")[1])
    return Verdict(p >= alpha, "Fisher exact, one-sided", p, alpha, **counts)


def _rate(k: int, n: int) -> str:
    return format_rate(k, n, wilson_interval(k, n))


def format_verdict(v: Verdict, run: Outcomes, base: Outcomes) -> str:
    word = "PASS" if v.passed else "FAIL"
    lines = [(f"{word}: `{run.policy}` {_rate(v.run_successes, v.run_trials)} vs baseline `{base.policy}` "
             f"{_rate(v.baseline_successes, v.baseline_trials)}")]
    if v.test == GRADED_TEST and run.config.get("clutter") is not None:
        mean_run = sum(run.probability.values()) / len(run.probability)
        mean_base = sum(base.probability.values()) / len(base.probability)
        lines[0] = lines[0].replace("vs baseline", "first attempts vs baseline")
        lines.append(f"  same {v.run_trials} clutter scenes: declutter rate {100 * mean_run:.1f}% vs {100 * mean_base:.1f}%; "
                     f"{v.run_only} scenes higher in the run, {v.baseline_only} in the baseline; paired sign-flip on "
                     f"the per-scene declutter rate, one-sided, p = {v.p_value:.3g} {'>=' if v.passed else '<'} "
                     f"alpha {v.alpha:g}")
    elif v.test == GRADED_TEST:
        mean_run = sum(run.probability.values()) / len(run.probability)
        mean_base = sum(base.probability.values()) / len(base.probability)
        lines.append(f"  same {v.run_trials} scenes, graded: success probability {100 * mean_run:.1f}% vs "
                     f"{100 * mean_base:.1f}%; {v.run_only} scenes higher in the run, {v.baseline_only} in the "
                     f"baseline; {v.test} p = {v.p_value:.3g} {'>=' if v.passed else '<'} alpha {v.alpha:g}")
    elif v.test.startswith("paired"):
        lines.append(f"  same {v.run_trials} scenes; {v.run_only} solved only by the run, {v.baseline_only} only by "
                     f"the baseline; {v.test} p = {v.p_value:.3g} {'>=' if v.passed else '<'} alpha {v.alpha:g}")
    else:
        lines.append(f"  different scenes; {v.test} p = {v.p_value:.3g} {'>=' if v.passed else '<'} alpha {v.alpha:g}")
    if not v.passed:
        lines.append("  the run's success rate is significantly below the baseline's")
    return "\n".join(lines)
