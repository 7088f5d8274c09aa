"""What `bench run` and `bench eval-rect` conclude: summary.json (one schema, built here by
summarize()) and per_object.md/.csv (formatted from the summary alone). The run folder's file
names and its one reader are bench.results.runs.

summary.json, SUMMARY_SCHEMA below: the header the command passes (what was run, its config,
provenance from bench.provenance) plus what summarize() computes from the trials. Readers
(bench report, bench gate, bench.results.tables) rely on the computed fields and `policy`.
"""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path

from bench.provenance import objects_hash
from bench.results.graded import graded_summary
from bench.results.runs import PER_OBJECT_CSV, PER_OBJECT_MD, SUMMARY_FILE, format_rate, is_crashed
from bench.stats import wilson_interval

# field -> (type, meaning). Required in every summary; commands add their own extra fields
# (bench run: robot, poses, seed, unsettled_scenes, timing_means_s; eval-rect: split, agreement).
SUMMARY_SCHEMA: dict[str, tuple[type | tuple[type, ...], str]] = {
    "metric_name": (str, "what a success is: 'Simulated grasp trials' or 'Rectangle metric'"),
    "policy": (str, "registered name or module:Class"),
    "policy_options": (dict, "--policy-opt KEY=VALUE as given"),
    "objects": (str, "object set (or data set) name"),
    "allow_mask": (bool, "whether the policy saw the object mask"),
    "config": (dict, "the full config (a run is a function of it and its seed)"),
    "versions": (dict, "package versions (bench.provenance)"),
    "git_commit": (str, "the code's commit, '-dirty' when it had changes"),
    "trials": (int, "trials counted (crashed units are not: they are the harness's faults, not the policy's)"),
    "successes": (int, "successful trials"),
    "success_rate": (float, "successes / trials (0 when there are none)"),
    "ci95": (list, "95% Wilson interval of the success rate"),
    "per_object": (dict, "object -> {successes, trials, failures: reason -> count}"),
    "failures": (dict, "failure reason -> count"),
    "openings_over_stroke": (int, ("counted trials whose executed grasp was wider than the gripper's stroke "
                                  "(the fingers opened to the stroke: opening_clipped in the records)")),
    "crashed": (int, ("units the harness failed to run (a worker died or hung, or the harness raised), "
                     "left out of every count above")),
    "crashed_units": (list, "each crashed unit's object, pose (or image) and cause, as in the records file"),
}
# Only in graded runs (bench run --repeats K / --friction-grade; bench.results.graded).
GRADED_SCHEMA: dict[str, tuple[type, str]] = {
    "graded": (dict, ("repeats, perturb, trials, success_probability (mean over scenes), ci95 (bootstrap), "
                     "per_object: object -> mean success probability")),
    "friction_grade": (dict, ("grasp_friction (default), levels, successes and success_rate at each level, ap "
                             "(the curve's mean)")),
}



def check_summary(summary: dict, source: str = "summary") -> None:
    """ValueError naming the first missing or mistyped field."""
    for key, (kind, meaning) in GRADED_SCHEMA.items():
        if key in summary and not isinstance(summary[key], kind):
            raise ValueError(f"{source}: '{key}' should be {kind.__name__} ({meaning})")
    for key, (kind, meaning) in SUMMARY_SCHEMA.items():
        if key not in summary:
            raise ValueError(f"{source}: missing '{key}' ({meaning})")
        if not isinstance(summary[key], kind) or (kind is int and isinstance(summary[key], bool)):
            raise ValueError(f"{source}: '{key}' should be {getattr(kind, '__name__', kind)}, "
                             f"got {type(summary[key]).__name__}")

def summarize(trials: list[dict], header: dict) -> dict:
    """Counts over `trials`; crashed units are listed apart and counted in none of them
    (as unsettled scenes are), so a harness fault never scores a policy. A policy_error
    (the policy raised or ran past its plan time limit) is the policy's, and counts."""
    crashed = [t for t in trials if is_crashed(t)]
    trials = [t for t in trials if not is_crashed(t)]
    per_object: dict[str, dict] = {}
    failures: Counter[str] = Counter()
    for t in trials:
        po = per_object.setdefault(t["object"], {"successes": 0, "trials": 0, "failures": {}})
        po["trials"] += 1
        po["successes"] += int(t["success"])
        if not t["success"]:
            failures[t["reason"]] += 1
            po["failures"][t["reason"]] = po["failures"].get(t["reason"], 0) + 1
    for po in per_object.values():
        po["failures"] = dict(sorted(po["failures"].items()))
    n = len(trials)
    k = sum(int(t["success"]) for t in trials)
    lo, hi = wilson_interval(k, n)
    out = {**header, "trials": n, "successes": k, "success_rate": k / n if n else 0.0,
           "ci95": [round(lo, 4), round(hi, 4)], "per_object": per_object, "failures": dict(sorted(failures.items())),
           "openings_over_stroke": sum(bool(t.get("opening_clipped")) for t in trials),
           "crashed": len(crashed),
           "crashed_units": [{k: t.get(k) for k in ("object", "pose", "image", "detail") if k in t} for t in crashed]}
    out.update(graded_summary(trials, header.get("config") or {}))
    hashes = {t["object"]: t["asset_hash"] for t in trials if t.get("asset_hash")}
    if hashes:  # bench run: what each object was, as simulated (bench.provenance.object_hash)
        out["asset_hashes"] = dict(sorted(hashes.items()))
        out["objects_hash"] = objects_hash(hashes)
    return out


def write_tables(summary: dict, out: Path) -> str:
    """per_object.csv and per_object.md (the paper's k/3 table), formatted from the summary
    alone; returns the markdown."""
    reasons = {oid: po.get("failures", {}) for oid, po in summary["per_object"].items()}
    with (out / PER_OBJECT_CSV).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["object", "successes", "trials", "rate", "failures"])
        for oid, po in summary["per_object"].items():
            fails = " ".join(f"{r}:{c}" for r, c in sorted(reasons.get(oid, {}).items()))
            w.writerow([oid, po["successes"], po["trials"], f"{po['successes'] / po['trials']:.3f}", fails])
    graded = summary.get("graded")
    lines = [f"# {summary['metric_name']}: policy `{summary['policy']}` on `{summary['objects']}`", ""]
    if graded:
        lines += [f"| object | success | success probability (K = {graded['repeats']}) | failures |", "|---|---|---|---|"]
    else:
        lines += ["| object | success | failures |", "|---|---|---|"]
    for oid, po in summary["per_object"].items():
        fails = ", ".join(f"{r} {c}" for r, c in sorted(reasons.get(oid, {}).items()))
        prob = f" {graded['per_object'][oid]:.2f} |" if graded and oid in graded["per_object"] else (" - |" if graded else "")
        lines.append(f"| {oid} | {po['successes']}/{po['trials']} |{prob} {fails} |")
    lines += ["", f"**Overall: {format_rate(summary['successes'], summary['trials'], summary['ci95'])}**", ""]
    if graded:
        lo, hi = graded["ci95"]
        lines.append(f"Success probability over {graded['repeats']} perturbed repeats: "
                     f"{100 * graded['success_probability']:.1f}% (95% bootstrap CI {100 * lo:.1f}-{100 * hi:.1f}%)")
    fg = summary.get("friction_grade")
    if fg:
        curve = ", ".join(f"{mu:g}: {100 * r:.1f}%" for mu, r in zip(fg["levels"], fg["success_rate"]))
        lines.append(f"Success by pad friction ({curve}); friction AP {100 * fg['ap']:.1f}%")
    if summary.get("failures"):
        lines.append("Failures: " + ", ".join(f"{r} {c}" for r, c in summary["failures"].items()))
    if summary.get("unsettled_scenes"):
        lines.append(f"Scenes left out, never at rest (not counted): {len(summary['unsettled_scenes'])} "
                     "(listed in summary.json's unsettled_scenes)")
    if summary.get("openings_over_stroke"):
        lines.append(f"Executed grasps wider than the gripper's stroke (opened to the stroke): "
                     f"{summary['openings_over_stroke']}")
    if summary.get("crashed"):
        units = ", ".join(f"{c['object']} {c.get('pose', c.get('image', ''))}".strip()
                          for c in summary.get("crashed_units", []))
        lines.append(f"Crashed units, not counted above (harness faults; causes in the records file): "
                     f"{summary['crashed']} ({units})")
    if summary.get("rejected"):
        lines.append("Rejected objects: " + ", ".join(f"{o} ({why})" for o, why in summary["rejected"].items()))
    md = "\n".join(lines) + "\n"
    (out / PER_OBJECT_MD).write_text(md)
    return md


def write_summary(summary: dict, out: Path) -> None:
    tmp = out / f"{SUMMARY_FILE}.tmp"
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    tmp.replace(out / SUMMARY_FILE)
