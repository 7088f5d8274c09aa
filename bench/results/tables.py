"""The README's and the documentation's tables, written from the committed runs (nobody types them):
`python -m bench.results.tables [--root results/baselines]`.

Reads, per policy P, the run folders `P_ycb_ur5`, `P_ycb_floating`, `P_random-test_ur5`,
the rectangle-metric folder `rect_P_random-test` and the latency file `plan_P.json`, all
under ROOT (`make ddnet-results` makes them), and pairs every policy with the centroid
baseline on the same scenes (`bench compare`'s exact McNemar test). A missing file is a "-".
`--readme README.md docs/*.md` rewrites the tables of those Markdown files in place, between their
`<!-- bench.results.tables:NAME -->` and `<!-- /bench.results.tables -->` markers (a file without
markers is left as it is).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from bench.errors import BenchError
from bench.results import capacity_tables, depth_tables, inputs_tables
from bench.results.cells import rate_cell, summary_or_none
from bench.results.compare import compare_runs
from bench.results.runs import CRASHED, FAILURE_REASONS, TRIALS_FILE, format_rate, read_json, read_trials
from bench.stats import wilson_interval

POLICIES = ("ddnet", "ddnet-strict", "ddnet-no-orientation", "ddnet-no-centre", "ddnet-no-matching", "grconvnet", "ggcnn",
            "dexnet", "dexnet-analytic", "centroid", "random")


def _p(root: Path, a: str, b: str, run: str) -> str:
    try:
        r = compare_runs(root / f"{a}_{run}", root / f"{b}_{run}", allow_partial=True)
    except BenchError:
        return "-"
    t = r["table"]
    return f"{r['p_value']:.2g} ({t['a_only']}:{t['b_only']})"


def comparison_table(root: Path) -> str:
    rows = [("| policy | YCB, UR5 | YCB, floating | test-split objects, UR5 | rectangle metric, test split "
            "| planning ms (median, 2 threads) | p vs centroid, YCB UR5 (A-only:B-only) | p vs ddnet, YCB UR5 |"),
            "|---|---|---|---|---|---|---|---|"]
    for p in POLICIES:
        runs = [summary_or_none(root / f"{p}_{r}") for r in ("ycb_ur5", "ycb_floating", "random-test_ur5")]
        rect = summary_or_none(root / f"rect_{p}_random-test")
        if all(s is None for s in runs) and rect is None:
            continue
        plan_path = root / f"plan_{p}.json"
        plan = f"{json.loads(plan_path.read_text())['median_ms']:.1f}" if plan_path.is_file() else "-"
        p_value = "-" if p == "centroid" else _p(root, p, "centroid", "ycb_ur5")
        p_ddnet = "-" if p == "ddnet" else _p(root, p, "ddnet", "ycb_ur5")
        rows.append(f"| `{p}` | {' | '.join(rate_cell(s) for s in runs)} | {rate_cell(rect)} | {plan} | {p_value} | {p_ddnet} |")
    return "\n".join(rows) + "\n"


# The DD-Net paper's grouping ablation (Table: SGT on Jacquard), for the side-by-side table. Its
# rows are the paper's strict grouping (no fallback), against `ddnet-strict`, the full method.
ABLATION = (("ddnet-no-matching", False, False, 52.5), ("ddnet-no-orientation", False, True, 55.1),
            ("ddnet-no-centre", True, False, 85.6), ("ddnet-strict", True, True, 89.4))
ABLATION_FULL = "ddnet-strict"


def ablation_table(root: Path) -> str:
    rows = [("| orientation matching | centre matching | policy | here: YCB, UR5 | paper: SGT on Jacquard | "
            f"p vs `{ABLATION_FULL}` (A-only:B-only) |"), "|---|---|---|---|---|---|"]
    for name, orient, centre, paper in ABLATION:
        s = summary_or_none(root / f"{name}_ycb_ur5")
        p_value = "-" if name == ABLATION_FULL else _p(root, name, ABLATION_FULL, "ycb_ur5")
        rows.append(f"| {'yes' if orient else 'no'} | {'yes' if centre else 'no'} | `{name}` | {rate_cell(s)} | "
                    f"{paper:.1f}% | {p_value} |")
    return "\n".join(rows) + "\n"


# The pairs the rectangle-baseline issue asks for, each on the same YCB UR5 scenes.
PAIRS = (("ddnet", "grconvnet"), ("grconvnet", "ggcnn"), ("grconvnet", "centroid"), ("ggcnn", "centroid"),
         ("ddnet", "ggcnn"))


def pairs_table(root: Path) -> str:
    rows = ["| A | B | YCB, UR5: p (A-only:B-only) | YCB, floating | test-split objects, UR5 |", "|---|---|---|---|---|"]
    for a, b in PAIRS:
        cells = [_p(root, a, b, run) for run in ("ycb_ur5", "ycb_floating", "random-test_ur5")]
        rows.append(f"| `{a}` | `{b}` | {' | '.join(cells)} |")
    return "\n".join(rows) + "\n"


def _trials(folder: Path) -> list[dict]:
    return read_trials(folder / TRIALS_FILE, keep_skipped=False)


def _mean_replans(folder: Path) -> str:
    counts = [t.get("replans", 0) for t in _trials(folder)]
    return f"{sum(counts) / len(counts):.1f}" if counts else "-"


def _lost_opening_ratio(closed: Path, open_: Path) -> str:
    """On the scenes open loop solves and closed loop fails: the median of the executed
    opening (metres) closed over open, by failure reason, e.g. "collision 17: 0.75"."""
    a = {(t["object"], t["pose"]): t for t in _trials(closed)}
    b = {(t["object"], t["pose"]): t for t in _trials(open_)}
    ratios: dict[str, list[float]] = {}
    for key, t in a.items():
        o = b.get(key)
        if o and o["success"] and not t["success"] and t.get("world_grasp") and o.get("world_grasp"):
            ratios.setdefault(t["reason"], []).append(t["world_grasp"]["opening_m"] / o["world_grasp"]["opening_m"])
    if not ratios:
        return "-"
    return ", ".join(f"{r} {len(v)}: {statistics.median(v):.2f}" for r, v in sorted(ratios.items(), key=lambda x: -len(x[1])))


def closed_loop_table(root: Path, policy: str = "ggcnn") -> str:
    """Open vs closed loop, with and without the push, from `{policy}-loop_{nudge}_{hz}hz`."""
    rows = [("| nudge | open loop (0 Hz) | closed loop (10 Hz) | replans per trial (10 Hz) | p, closed vs open "
            "(closed-only:open-only) | scenes lost by closing the loop: opening closed/open (median) |"),
            "|---|---|---|---|---|---|"]
    for nudge in ("none", "push"):
        open_, closed = (root / f"{policy}-loop_{nudge}_{hz}hz" for hz in (0, 10))
        try:
            r = compare_runs(closed, open_, allow_partial=True)
            p_value = f"{r['p_value']:.2g} ({r['table']['a_only']}:{r['table']['b_only']})"
        except BenchError:
            p_value = "-"
        rows.append(f"| {nudge} | {rate_cell(summary_or_none(open_))} | {rate_cell(summary_or_none(closed))} | {_mean_replans(closed)} "
                    f"| {p_value} | {_lost_opening_ratio(closed, open_)} |")
    return "\n".join(rows) + "\n"


def perf_table(root: Path) -> str:
    """`make perf`'s table, as bench.measure.perf wrote it (root/perf/perf.md)."""
    path = root / "perf" / "perf.md"
    return path.read_text() if path.is_file() else "(no perf/perf.md yet: run `make perf`)\n"


def perf_targets_table(root: Path) -> str:
    """The rows of `make perf`'s table that have a target (the README's summary; the whole table is in
    docs/performance.md)."""
    path = root / "perf" / "perf.md"
    if not path.is_file():
        return "(no perf/perf.md yet: run `make perf`)\n"
    lines = path.read_text().splitlines()
    head, rows = lines[:2], lines[2:]
    targeted = [r for r in rows if r.rstrip().rstrip("|").rsplit("|", 1)[-1].strip()]
    return "\n".join(head + targeted) + "\n"


def _written_table(root: Path, rel: str, make: str) -> str:
    """A table that a measuring command wrote as Markdown under root, or what to run when it has not."""
    path = root / rel
    return path.read_text() if path.is_file() else f"(no {rel} yet: run `{make}`)\n"


def capacity_table(root: Path) -> str:
    """DD-Net's encoders: parameters and training-step time (policies.ddnet.capacity wrote root/ddnet-capacity/capacity.md)."""
    return _written_table(root, "ddnet-capacity/capacity.md", "make perf-ddnet-capacity")


def large_curve_table(root: Path) -> str:
    """The ResNet-18 (width 48) DD-Net's learning curve: bench.measure.learning_curve wrote it beside the
    baselines, in results/curves/ddnet-resnet18-w48/curve.md (root is results/baselines)."""
    return _written_table(root.parent / "curves", "ddnet-resnet18-w48/curve.md",
                          "make curve-ddnet-large BACKBONE=resnet18 WIDTH=48")


def graded_grid_table(root: Path) -> str:
    """Every shipped policy on graded-eval, per difficulty bin and per cell (bench.measure.graded_grid wrote
    root/graded-grid/grid.md)."""
    return _written_table(root, "graded-grid/grid.md", "make graded-grid-results")


def graded_curve_table(root: Path) -> str:
    """Every shipped policy's success per difficulty bin on graded-eval (root/graded-grid/curve.md)."""
    return _written_table(root, "graded-grid/curve.md", "make graded-grid-results")


def failure_table(root: Path) -> str:
    """Every failure reason's share of the trials, per shipped policy on YCB (both robots),
    and the scenes left out (never at rest) and crashed units, which no share counts."""
    reasons = [r for r in FAILURE_REASONS if r != CRASHED]
    rows = ["| policy | robot | trials | success | " + " | ".join(f"`{r}`" for r in reasons)
            + " | scenes skipped (never at rest) | crashed |", "|---|---|---|---|" + "---|" * len(reasons) + "---|---|"]
    for p in POLICIES:
        for robot in ("ur5", "floating"):
            s = summary_or_none(root / f"{p}_ycb_{robot}")
            if s is None or not s["trials"]:
                continue
            n, fails = s["trials"], s.get("failures", {})
            shares = " | ".join(f"{100 * fails.get(r, 0) / n:.1f}%" if fails.get(r) else "-" for r in reasons)
            rows.append(f"| `{p}` | {robot} | {n} | {100 * s['successes'] / n:.1f}% | {shares} | "
                        f"{len(s.get('unsettled_scenes', []))} | {s.get('crashed', 0)} |")
    return "\n".join(rows) + "\n"


def byo_table(root: Path) -> str:
    """The published GR-ConvNet checkpoint (imported: root/byo/grconvnet-public*_*) beside the shipped
    grconvnet and the centroid on YCB, with each camera and width scale, paired against the imported one."""
    def folder(policy: str, robot: str, camera: str) -> Path:
        suffix = "" if camera == "graspbench" else "_jacquard-camera"
        if policy.startswith("grconvnet-public") or camera != "graspbench":
            return root / "byo" / f"{policy}_ycb_{robot}{suffix}"
        return root / f"{policy}_ycb_{robot}"

    rows = [("| camera | width scale | robot | poses | imported checkpoint | shipped `grconvnet` (p; its-only:imported-only) | "
            "`centroid` (p; its-only:imported-only) |"),
            "|---|---|---|---|---|---|---|"]
    for camera, width_scale, variant in (("graspbench", 150, ""), ("graspbench", 112, "-w112"), ("jacquard", 150, "")):
        for robot in ("ur5", "floating"):
            pub = folder(f"grconvnet-public{variant}", robot, camera)
            s_pub = summary_or_none(pub)
            if s_pub is None:
                continue
            cells = []
            for other in ("grconvnet", "centroid"):
                o = folder(other, robot, camera)
                if summary_or_none(o) is None:
                    cells.append("-")
                    continue
                cmp = compare_runs(o, pub, allow_partial=True)
                t = cmp["table"]
                cells.append(f"{format_rate(cmp['a']['successes'], cmp['n'], cmp['a']['ci95'], label='')} "
                             f"(p = {cmp['p_value']:.2g}, {t['a_only']}:{t['b_only']})")
            poses = (s_pub.get("config") or {}).get("poses", "?")
            rows.append(f"| `{camera}` | {width_scale} | {robot} | {poses} | {rate_cell(s_pub)} | {cells[0]} | {cells[1]} |")
    return "\n".join(rows) + "\n"


def byo_rect_table(root: Path) -> str:
    """The same three on the real Jacquard sample images (rectangle metric; root/byo/rect_*_jacquard-samples_*),
    under each camera's intrinsics, paired by image against the imported checkpoint."""
    rows = [("| intrinsics | imported checkpoint | shipped `grconvnet` (p; its-only:imported-only) | "
            "`centroid` (p; its-only:imported-only) |"), "|---|---|---|---|"]
    for camera in ("jacquard", "graspbench"):
        def folder(policy: str) -> Path:
            return root / "byo" / f"rect_{policy}_jacquard-samples_{camera}-camera"

        s_pub = summary_or_none(folder("grconvnet-public"))
        if s_pub is None:
            continue
        cells = []
        for other in ("grconvnet", "centroid"):
            if summary_or_none(folder(other)) is None:
                cells.append("-")
                continue
            cmp = compare_runs(folder(other), folder("grconvnet-public"), allow_partial=True)
            t = cmp["table"]
            cells.append(f"{cmp['a']['successes']}/{cmp['n']} (p = {cmp['p_value']:.2g}, {t['a_only']}:{t['b_only']})")
        rows.append(f"| `{camera}` | {s_pub['successes']}/{s_pub['trials']} | {cells[0]} | {cells[1]} |")
    return "\n".join(rows) + "\n"


def perf_before_table(root: Path) -> str:
    """`make perf`'s table as it was before the squeeze's shorter step (root/perf/perf_before.md, kept)."""
    path = root / "perf" / "perf_before.md"
    return path.read_text() if path.is_file() else "(no perf/perf_before.md)\n"


def sensitivity_table(root: Path) -> str:
    """`make sensitivity`'s table, as bench.measure.sensitivity wrote it (root/perf/sensitivity.md)."""
    path = root / "perf" / "sensitivity.md"
    return path.read_text() if path.is_file() else "(no perf/sensitivity.md yet: run `make sensitivity`)\n"


def judge_cases_table(root: Path) -> str:
    """The judge's case table (bench.measure.judge_cases wrote root/perf/judge_cases.json)."""
    path = root / "perf" / "judge_cases.json"
    if not path.is_file():
        return "(no perf/judge_cases.json yet: run `make perf-judge`)\n"
    doc = read_json(path)
    cols = doc["profiles"]
    rows = ["| object (UR5, scene seed) | seen under the old judge | a real padded 2F-140 | fingers touch | "
            + " | ".join(f"`{c}`" for c in cols) + " |", "|---|---|---|---|" + "---|" * len(cols)]
    for c in doc["cases"]:
        t = c.get("touch") or {}
        touch = f"{t['above_centre_cm']:+.1f} cm from the centre's height, surface {t['slope_deg']:.0f} deg off vertical" if t else "-"
        rows.append(f"| `{c['object']}` ({c['seed']}) | {c['seen']} | {c['real']} | {touch} | "
                    + " | ".join(c[k] for k in cols) + " |")
    m = doc["mug"]

    def mug(name: str) -> str:
        return "; ".join(f"{robot}: {m[f'{name}_{robot}']['successes']}/{m[f'{name}_{robot}']['trials']} "
                         f"({', '.join(m[f'{name}_{robot}']['reasons'])})" for robot in ("ur5", "floating"))
    rows.append(f"| `{m['object']}`, centroid's grasps on its first {m['poses']} scenes | {m['seen']} | {m['real']} | - | "
                + " | ".join(mug(k) for k in cols) + " |")
    return "\n".join(rows) + "\n"


# The shipped weights' training records (bench train + bench select write them): the iteration
# curve at the final data size.
REPO = Path(__file__).resolve().parents[2]
SHIPPED_RECORDS = {"ddnet": "policies/ddnet/weights/training.json",
                   "ggcnn": "policies/rectangle/weights/ggcnn/training.json"}


def final_size_curve_table(root: Path, repo: Path = REPO) -> str:
    """Per snapshot of each shipped network's training: steps, training loss, validation loss
    (where it was computed) and simulated success on the validation scenes (`bench select`)."""
    rows = [("| policy | epoch | steps | training images | training loss | validation loss | "
            "validation success (UR5) | shipped |"), "|---|---|---|---|---|---|---|---|"]
    for policy, rel in SHIPPED_RECORDS.items():
        path = repo / rel
        if not path.is_file():
            continue
        record = read_json(path)
        selection = record.get("selection") or {}
        history = {h["epoch"]: h for h in record["history"]}
        images = record["split"]["train_images"]
        per_epoch = -(-images // record["train"]["batch_size"])
        for label, c in selection.get("candidates", {}).items():
            if label == "final":
                continue
            epoch = int(label.split("_")[1])
            h = history.get(epoch, {})
            val = f"{h['val_loss']:.4g}" if h.get("val_loss") is not None else "-"
            shipped = "yes" if label == selection.get("chosen") else ""
            rows.append(f"| `{policy}` | {epoch} | {epoch * per_epoch:,} | {images} | {h.get('train_loss', float('nan')):.4g} "
                        f"| {val} | {format_rate(c['successes'], c['trials'], wilson_interval(c['successes'], c['trials']), label='')} "
                        f"| {shipped} |")
    return "\n".join(rows) + "\n"


def _pair(a: Path, b: Path) -> str:
    """`bench compare`'s exact McNemar p of two runs on the same scenes (A-only:B-only), or "-"."""
    try:
        r = compare_runs(a, b, allow_partial=True)
    except BenchError:
        return "-"
    return f"p = {r['p_value']:.2g}, {r['table']['a_only']}:{r['table']['b_only']}"


def _pooled(folders: list[Path]) -> str:
    runs = [summary_or_none(f) for f in folders]
    if any(r is None for r in runs):
        return "-"
    return rate_cell({"successes": sum(r["successes"] for r in runs), "trials": sum(r["trials"] for r in runs)})


def transfer_table(root: Path) -> str:
    """DD-Net's shipped weights against the same training mixed with jacquard-camera, random-looks
    renders (make transfer-results, under root/transfer): the real Jacquard samples (rectangle
    metric), YCB through the jacquard camera, and the 440 validation scenes; p against the shipped."""
    t = root / "transfer"
    val = {"ddnet": [root / "ddnet-decoding" / f"ddnet-tipfloor_{s}-val_ur5" for s in ("random400", "household300g")],
           "ddnet-mixed": [t / f"ddnet-mixed_{s}-val_ur5" for s in ("random400", "household300g")]}
    cols = [("Jacquard samples, rectangle metric", "rect_{}_jacquard-samples"),
            ("YCB, UR5, jacquard camera", "{}_ycb_ur5_jacquard-camera"),
            ("YCB, UR5, jacquard camera, random looks", "{}_ycb_ur5_jacquard-camera_random-looks")]
    rows = ["| weights | " + " | ".join(c for c, _ in cols) + " | validation scenes (graspbench camera) |",
            "|---|" + "---|" * (len(cols) + 1)]
    names = {"ddnet": "shipped (graspbench renders)", "ddnet-mixed": "mixed with jacquard-camera, random-looks renders"}
    for w in ("ddnet", "ddnet-mixed"):
        cells = []
        for _, pattern in cols:
            run = t / pattern.format(w)
            cell = rate_cell(summary_or_none(run))
            if w != "ddnet" and cell != "-":
                cell += f" ({_pair(run, t / pattern.format('ddnet'))})"
            cells.append(cell)
        v = _pooled(val[w])
        if w != "ddnet" and v != "-":
            v += " (" + "; ".join(_pair(a, b) for a, b in zip(val[w], val["ddnet"])) + ")"
        rows.append(f"| {names[w]} | " + " | ".join(cells) + f" | {v} |")
    centroid = [rate_cell(summary_or_none(root / "byo" / "rect_centroid_jacquard-samples_jacquard-camera")),
                rate_cell(summary_or_none(root / "byo" / "centroid_ycb_ur5_jacquard-camera")),
                rate_cell(summary_or_none(t / "centroid_ycb_ur5_jacquard-camera_random-looks"))]
    rows.append("| `centroid`, for scale | " + " | ".join(centroid) + " | - |")
    return "\n".join(rows) + "\n"


CLUTTER_POLICIES = ("ddnet", "grconvnet", "ggcnn", "dexnet", "dexnet-analytic", "centroid-parts", "centroid", "random")


def clutter_table(root: Path) -> str:
    """Every policy's clutter baseline (ROOT/clutter/P_ycb_pile5_ur5 and _packed5_): rates, and the paired tests
    against centroid-parts on the same scenes (bench.results.clutter)."""
    from bench.results.clutter import compare_clutter

    rows = ["| policy | scene | scenes | grasp success (attempts) | declutter (objects) | first attempt | attempts per "
            "cleared object | double picks | knocked off | vs centroid-parts: first attempt p (A:B) | declutter p (A:B) |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for kind in ("pile", "packed"):
        for pol in CLUTTER_POLICIES:
            folder = root / "clutter" / f"{pol}_ycb_{kind}5_ur5"
            s = summary_or_none(folder)
            if s is None:
                continue
            vs = "-", "-"
            ref = root / "clutter" / f"centroid-parts_ycb_{kind}5_ur5"
            if pol != "centroid-parts" and summary_or_none(ref) is not None:
                c = compare_clutter(folder, ref, allow_partial=True)
                f, d = c["first_attempt"], c["declutter"]
                vs = (f"{f['p_value']:.2g} ({f['only_a']}:{f['only_b']})", f"{d['p_value']:.2g} ({d['a_better']}:{d['b_better']})")
            apc = s["attempts_per_cleared_object"]
            rows.append(f"| {pol} | {kind} | {s['scenes']} | {format_rate(s['successes'], s['attempts'], s['success_ci95'], label='')} "
                        f"| {s['cleared']}/{s['objects']} = {100 * s['declutter_rate']:.1f}% "
                        f"({100 * s['declutter_ci95'][0]:.1f}-{100 * s['declutter_ci95'][1]:.1f}) "
                        f"| {s['first_attempt_successes']}/{s['scenes']} | {'-' if apc is None else f'{apc:.2f}'} "
                        f"| {s['double_picks']} | {s['knocked_off']} | {vs[0]} | {vs[1]} |")
    return "\n".join(rows) + "\n"


def clutter_physics_table(root: Path) -> str:
    """The clutter baselines' physics, per scene kind over every policy's run (the 1% targets of
    docs/clutter.md): scenes skipped unsettled, attempts ending in `sim_error`, scene runs that
    ended because what was left did not come to rest after an attempt, and scenes dropped again
    before they settled."""
    rows = ["| scene | runs | scenes skipped (never settled) | `sim_error` attempts | scene runs ended unsettled "
            "after an attempt | scenes dropped more than once |", "|---|---|---|---|---|---|"]
    for kind in ("pile", "packed"):
        runs = skipped = scenes = attempts = sim_errors = unsettled = played = redropped = 0
        for pol in CLUTTER_POLICIES:
            folder = root / "clutter" / f"{pol}_ycb_{kind}5_ur5"
            s = summary_or_none(folder)
            if s is None:
                continue
            records = [json.loads(line) for line in (folder / "scenes.jsonl").read_text().splitlines() if line.strip()]
            runs += 1
            skipped += len(s["skipped_scenes"])
            scenes += len(records)
            attempts += s["attempts"]
            sim_errors += s["failure_reasons"].get("sim_error", 0)
            unsettled += s["unsettled_after_attempt"]
            played += s["scenes"]
            redropped += sum(r.get("drop_attempts", 1) > 1 for r in records if "skipped" not in r)
        if runs:
            rows.append(f"| {kind} | {runs} | {skipped}/{scenes} = {100 * skipped / scenes:.1f}% "
                        f"| {sim_errors}/{attempts} = {100 * sim_errors / max(attempts, 1):.1f}% "
                        f"| {unsettled}/{played} = {100 * unsettled / max(played, 1):.1f}% "
                        f"| {redropped}/{played} |")
    return "\n".join(rows) + "\n"


def depth_table(root: Path) -> str:
    return depth_tables.depth_table(root, POLICIES)


TABLES = {"graded-grid": graded_grid_table, "graded-grid-curve": graded_curve_table, "ddnet-capacity": capacity_table, "depth": depth_table, "depth-retrained": depth_tables.retrained_table,
          "ddnet-capacity-success": capacity_tables.capacity_success_table, "ddnet-goal": capacity_tables.goal_table,
          "ddnet-inputs": inputs_tables.inputs_table,
          "stereo-planes": depth_tables.planes_table, "stereo-invalid": depth_tables.invalid_table, "clutter": clutter_table, "clutter-physics": clutter_physics_table, "comparison": comparison_table, "failures": failure_table, "ablation": ablation_table, "pairs": pairs_table, "perf": perf_table, "perf-targets": perf_targets_table,
          "closed-loop": closed_loop_table, "judge-cases": judge_cases_table,
          "sensitivity": sensitivity_table, "perf-before": perf_before_table, "byo": byo_table,
          "byo-rect": byo_rect_table, "final-size-curve": final_size_curve_table, "ddnet-large-curve": large_curve_table,
          "transfer": transfer_table}


def fill_markers(text: str, root: Path) -> str:
    """Replace each `<!-- bench.results.tables:NAME -->` ... `<!-- /bench.results.tables -->` block's body with
    the table NAME, written afresh from the runs under root."""
    out, pos = [], 0
    while (start := text.find("<!-- bench.results.tables:", pos)) >= 0:
        head_end = text.index("-->", start) + 3
        name = text[start + len("<!-- bench.results.tables:"): head_end - 3].strip()
        if name not in TABLES:
            raise BenchError(f"unknown table '{name}' in a bench.results.tables marker (known: {', '.join(TABLES)})")
        end = text.index("<!-- /bench.results.tables -->", head_end)
        out += [text[pos:head_end], "\n", TABLES[name](root)]
        pos = end
    return "".join(out) + text[pos:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default="results/baselines")
    parser.add_argument("--readme", nargs="+", default=[], metavar="MD",
                        help="rewrite the marked tables of these Markdown files in place (README.md docs/*.md)")
    args = parser.parse_args()
    root = Path(args.root)
    if args.readme:
        for path in map(Path, args.readme):
            text = path.read_text()
            if "<!-- bench.results.tables:" in text:
                path.write_text(fill_markers(text, root))
                print(f"rewrote the marked tables of {path}")
        return
    print("\n".join(fn(root) for fn in TABLES.values()), end="")


if __name__ == "__main__":
    main()
