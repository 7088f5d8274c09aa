"""Compare two runs trial by trial: a paired 2x2 table and the exact McNemar test.

Runs made with the same seed and objects meet the same scenes: a trial is identified by
(object, pose, scene_seed), so each scene is tried once by each policy. Rectangle-metric
folders (`bench eval-rect`) pair the same way by image: (object, image). Pairing removes the
scene-to-scene variation (easy objects, awkward drops) that an unpaired comparison of two
success rates must carry, which is why this test needs far fewer trials (bench/stats.py).
"""

from __future__ import annotations

from pathlib import Path

from bench.errors import BenchError
from bench.graded_stats import sign_flip_test
from bench.results.clutter import compare_clutter, format_clutter_compare, refuse_mixed
from bench.results.runs import TRIALS_FILE, format_rate, is_crashed, open_run
from bench.stats import mcnemar_exact, wilson_interval

Key = tuple  # (object, pose, scene_seed) for trials, (object, image) for the rectangle metric
ALPHA = 0.05


def trial_key(row: dict) -> Key:
    """What pairs a row with its partner: its scene, or for the rectangle metric its image."""
    if "image" in row and "scene_seed" not in row:
        return str(row["object"]), str(row["image"])
    return str(row["object"]), int(row["pose"]), int(row["scene_seed"])


def outcomes_by_scene(rows: list[dict], source: str) -> dict[Key, bool]:
    """success by trial_key; BenchError on a malformed or repeated trial."""
    success: dict[Key, bool] = {}
    for row in rows:
        try:
            key = trial_key(row)
            ok = bool(row["success"])
        except (KeyError, TypeError, ValueError) as exc:
            raise BenchError(f"{source}: a row lacks object/pose/scene_seed (or object/image)/success ({exc})") from None
        if key in success:
            raise BenchError(f"{source}: trial {key} appears twice")
        success[key] = ok
    return success


def probabilities_by_scene(rows: list[dict]) -> dict[Key, float]:
    """success_probability by trial_key, for a graded run (`bench run --repeats K`): every
    row must have one; {} for a one-shot run."""
    if not rows or any("success_probability" not in r for r in rows):
        return {}
    return {trial_key(r): float(r["success_probability"]) for r in rows}


def graded_comparison(prob_a: dict[Key, float], prob_b: dict[Key, float], keys: list[Key]) -> dict | None:
    """The paired sign-flip test on two graded runs' per-scene success probabilities
    (bench.graded_stats), or None unless both runs are graded on every key."""
    if not keys or any(k not in prob_a or k not in prob_b for k in keys):
        return None
    diffs = [prob_a[k] - prob_b[k] for k in keys]
    mean_a = sum(prob_a[k] for k in keys) / len(keys)
    mean_b = sum(prob_b[k] for k in keys) / len(keys)
    return {"a": round(mean_a, 6), "b": round(mean_b, 6), "difference": round(mean_a - mean_b, 6),
            "a_higher": sum(d > 0 for d in diffs), "b_higher": sum(d < 0 for d in diffs),
            "p_value": sign_flip_test(diffs), "test": "paired sign-flip on success probability, two-sided"}


def without_crashed(rows: list[dict], source: str, allow_crashed: bool) -> tuple[list[dict], set[Key]]:
    """The rows that are trials, and the keys of the crashed units: a BenchError when there
    are any, unless `allow_crashed` (they are then left out, as they are of summary.json)."""
    crashed = [r for r in rows if is_crashed(r)]
    if crashed and not allow_crashed:
        raise BenchError(f"{source}: {len(crashed)} units crashed (harness faults, e.g. "
                         f"{crashed[0].get('object')} {crashed[0].get('pose')}: {crashed[0].get('detail')}); "
                         "rerun the run to retry them, or pass --allow-crashed to leave those scenes out")
    keys = set(outcomes_by_scene(crashed, source)) if crashed else set()
    return [r for r in rows if not is_crashed(r)], keys


def _load_run(folder: Path, allow_crashed: bool = False) -> tuple[dict[Key, bool], dict[Key, str], dict, set[Key],
                                                                   dict[Key, float]]:
    """success and object by trial key, the summary (with at least its `policy`), the
    keys of crashed units (see without_crashed) and, for a graded run, success probabilities."""
    run = open_run(folder)
    rows, crashed = without_crashed(run.trials, str(folder), allow_crashed)
    success = outcomes_by_scene(rows, str(folder / TRIALS_FILE))
    objects = {key: key[0] for key in success}
    return success, objects, {**run.summary, "policy": run.policy}, crashed, probabilities_by_scene(rows)


def _side(folder: Path, summary: dict, success: dict[Key, bool], keys: list[Key]) -> dict:
    k = sum(success[key] for key in keys)
    n = len(keys)
    lo, hi = wilson_interval(k, n)
    policy = str(summary.get("policy", "?"))
    return {"name": f"{policy} ({folder})", "policy": policy, "folder": str(folder),
            "robot": summary.get("robot"), "successes": k, "rate": k / n, "ci95": [lo, hi]}


def _config_differences(sa: dict, sb: dict) -> list[str]:
    """Config fields that differ (dotted paths), apart from the policy and which trials were
    run: a scene or trial setting that differs changes what a 'same scene' means. A field that
    only one run records (added to graspbench after the other run was made) is marked "(A only)"
    or "(B only)": the older run ran with that field's behaviour before it existed."""
    out: list[str] = []

    def walk(a: dict, b: dict, path: str) -> None:
        for k in sorted(set(a) | set(b)):
            if not path and k in ("policy", "limit", "poses"):
                continue
            if k not in a or k not in b:
                out.append(f"{path}{k} ({'A' if k in a else 'B'} only)")
            elif isinstance(a[k], dict) and isinstance(b[k], dict):
                walk(a[k], b[k], f"{path}{k}.")
            elif a[k] != b[k]:
                out.append(f"{path}{k}")

    walk(sa.get("config") or {}, sb.get("config") or {}, "")
    return out


def compare_runs(run_a: Path, run_b: Path, allow_partial: bool = False, allow_crashed: bool = False) -> dict:
    """Pair two runs' trials on (object, pose, scene_seed) and test A against B.

    BenchError when a folder has no trials.jsonl, when no trial pairs up, when some
    trial of one run has no partner in the other (unless allow_partial: then only the
    pairs are compared and the counts left out are recorded in "unmatched"), or when a
    run has crashed units (unless allow_crashed: a scene that crashed in either run is
    then left out of both, and the counts are recorded in "crashed").
    """
    run_a, run_b = Path(run_a), Path(run_b)
    if refuse_mixed(run_a, run_b):
        return compare_clutter(run_a, run_b, allow_partial, allow_crashed)
    succ_a, obj_a, sum_a, crashed_a, prob_a = _load_run(run_a, allow_crashed)
    succ_b, obj_b, sum_b, crashed_b, prob_b = _load_run(run_b, allow_crashed)
    for succ in (succ_a, succ_b):  # a scene with no outcome in one run pairs with nothing
        for key in crashed_a | crashed_b:
            succ.pop(key, None)
    shared = sorted(succ_a.keys() & succ_b.keys())
    only_a, only_b = len(succ_a) - len(shared), len(succ_b) - len(shared)
    if not shared:
        raise BenchError(f"{run_a} and {run_b}: no trial pairs up on (object, pose, scene_seed) or (object, image) "
                         f"({len(succ_a)} and {len(succ_b)} trials); were they run with the same seed and objects?")
    if (only_a or only_b) and not allow_partial:
        raise BenchError(f"{run_a} and {run_b} are not of the same scenes: {only_a} trials of A and {only_b} "
                         f"of B have no partner; allow a partial comparison to use the {len(shared)} that pair up")
    graded = graded_comparison(prob_a, prob_b, shared)
    table = {"both": 0, "a_only": 0, "b_only": 0, "neither": 0}
    per_obj: dict[str, list[float]] = {}  # object -> [A successes, B successes, trials, A and B probability sums]
    for key in shared:
        a, b = succ_a[key], succ_b[key]
        table["both" if a and b else "a_only" if a else "b_only" if b else "neither"] += 1
        row = per_obj.setdefault(obj_a[key], [0, 0, 0, 0.0, 0.0])
        row[0] += a
        row[1] += b
        row[2] += 1
        if graded:
            row[3] += prob_a[key]
            row[4] += prob_b[key]
    side_a = _side(run_a, sum_a, succ_a, shared)
    side_b = _side(run_b, sum_b, succ_b, shared)
    rows = [{"object": o, "a_successes": ka, "b_successes": kb, "trials": n, "difference": (ka - kb) / n}
            for o, (ka, kb, n, _, _) in per_obj.items()]
    if graded:  # each object's mean success probability too: one-shot verdicts can agree where the grasps do not
        for r, (_, _, n, pa, pb) in zip(rows, per_obj.values(), strict=True):
            r["a_probability"], r["b_probability"] = round(pa / n, 6), round(pb / n, 6)
            r["probability_difference"] = round(r["a_probability"] - r["b_probability"], 6)
    # the largest differences first (one-shot, then graded); ties by name, for a stable table
    rows.sort(key=lambda r: (-abs(r["difference"]), -abs(r.get("probability_difference", 0.0)), r["object"]))
    return {"a": side_a, "b": side_b, "n": len(shared), "table": table,
            "difference": side_a["rate"] - side_b["rate"],
            "p_value": mcnemar_exact(table["a_only"], table["b_only"]),
            "unmatched": {"a": only_a, "b": only_b},
            "crashed": {"a": len(crashed_a), "b": len(crashed_b)},
            "config_differences": _config_differences(sum_a, sum_b),
            "graded": graded,
            "per_object": rows}


def format_compare(result: dict) -> str:
    """Markdown: the paired 2x2 table, both rates with 95% intervals, the McNemar verdict,
    and the objects on which A and B differ."""
    if result.get("kind") == "clutter":
        return format_clutter_compare(result)
    a, b, t, n = result["a"], result["b"], result["table"], result["n"]
    lines = [f"# A = `{a['name']}` vs B = `{b['name']}`: {n} paired trials", ""]
    um = result.get("unmatched", {})
    if um.get("a") or um.get("b"):
        lines += [f"Partial comparison: {um['a']} trials of A and {um['b']} of B had no partner and were left out.", ""]
    cr = result.get("crashed", {})
    if cr.get("a") or cr.get("b"):
        lines += [f"Crashed units: {cr['a']} in A and {cr['b']} in B; their scenes were left out of both runs.", ""]
    if result.get("config_differences"):
        named = [f"`{k.split(' (')[0]}`" + (f" ({k.split(' (')[1]}" if " (" in k else "")
                 for k in result["config_differences"]]
        lines += ["Note: the runs' configs differ in " + ", ".join(named) + ".", ""]
    lines += ["| | B success | B failure | total |", "|---|---|---|---|",
              f"| **A success** | {t['both']} | {t['a_only']} | {t['both'] + t['a_only']} |",
              f"| **A failure** | {t['b_only']} | {t['neither']} | {t['b_only'] + t['neither']} |",
              f"| **total** | {t['both'] + t['b_only']} | {t['a_only'] + t['neither']} | {n} |", ""]
    for tag, s in (("A", a), ("B", b)):
        lines.append(f"- {tag}: {format_rate(s['successes'], n, s['ci95'])}")
    p = result["p_value"]
    lines.append(f"- Difference A - B: {100 * result['difference']:+.1f} points; "
                 f"exact McNemar p = {p:.4g} ({t['a_only']} A-only vs {t['b_only']} B-only pairs)")
    if p <= ALPHA:
        better = "A" if t["a_only"] > t["b_only"] else "B"
        lines.append(f"- Verdict: {better} is better at alpha {ALPHA:g}.")
    else:
        lines.append(f"- Verdict: no significant difference at alpha {ALPHA:g} "
                     "(which is not evidence that they are equal).")
    g = result.get("graded")
    if g:
        lines.append(f"- Success probability (graded): A {100 * g['a']:.1f}%, B {100 * g['b']:.1f}%, "
                     f"{100 * g['difference']:+.1f} points; {g['test']} p = {g['p_value']:.4g} "
                     f"({g['a_higher']} scenes higher for A, {g['b_higher']} for B)")
    lines += ["", "## Objects where A and B differ", ""] + _per_object_lines(result["per_object"], bool(g))
    return "\n".join(lines) + "\n"


def _per_object_lines(rows: list[dict], graded: bool) -> list[str]:
    """The objects whose one-shot successes differ, or for two graded runs whose success
    probabilities differ too, as a Markdown table."""
    differ = [r for r in rows if r["a_successes"] != r["b_successes"] or (graded and r["probability_difference"])]
    if not differ:
        return ["None: A and B have the same successes on every object"
                + (" and the same success probabilities." if graded else ".")]
    if not graded:
        return ["| object | A | B | difference |", "|---|---|---|---|"] + [
            f"| {r['object']} | {r['a_successes']}/{r['trials']} | {r['b_successes']}/{r['trials']} | "
            f"{100 * r['difference']:+.0f} pts |" for r in differ]
    return ["| object | A | B | difference | A success probability | B success probability | difference |",
            "|---|---|---|---|---|---|---|"] + [
        f"| {r['object']} | {r['a_successes']}/{r['trials']} | {r['b_successes']}/{r['trials']} | "
        f"{100 * r['difference']:+.0f} pts | {100 * r['a_probability']:.1f}% | {100 * r['b_probability']:.1f}% | "
        f"{100 * r['probability_difference']:+.1f} pts |" for r in differ]
