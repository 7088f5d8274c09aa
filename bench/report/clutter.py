"""`bench report` of clutter runs (bench.engine.clutter): each run's rates and per-object table,
every scene's attempts drawn on the image each was planned on (green: success, red: failure),
and, for two or more runs, the paired tests of bench.results.clutter. report.md (with
report_files/) and a self-contained report.html."""

from __future__ import annotations

import base64
import html
import json
from itertools import combinations
from pathlib import Path

from bench.errors import BenchError
from bench.report.figures import draw_grasp, failure_chart, jpeg, read_rgb
from bench.results.clutter import SCENES_FILE, compare_clutter
from bench.results.runs import OBSERVATIONS_DIR, read_trials

FILES_DIR = "report_files"
ATTEMPT_PX = 200


def _verdict(a: dict) -> str:
    return "success" if a["success"] else f"{a['reason']}" + (f": {a['detail']}" if a.get("detail") else "")


def clutter_content(folders: list[Path]) -> dict:
    images: dict[str, bytes] = {}
    runs = []
    for i, folder in enumerate(folders):
        summary_path = folder / "summary.json"
        if not summary_path.is_file():
            raise BenchError(f"{folder}: no summary.json (the clutter run has not finished; run it again to finish it)")
        s = json.loads(summary_path.read_text())
        chart = f"run{i}_failures.png"
        images[chart] = failure_chart(s["failure_reasons"], f"failure reasons: {s['policy']}")
        scenes = []
        for r in read_trials(folder / SCENES_FILE, keep_skipped=False):
            attempts = []
            for a in r.get("attempts", []):
                obs = folder / OBSERVATIONS_DIR / f"scene_{r['scene']:04d}_{a['attempt']}.jpg"
                key = None
                if obs.is_file():
                    key = f"run{i}_scene{r['scene']:04d}_{a['attempt']}.jpg"
                    images[key] = jpeg(draw_grasp(read_rgb(obs), a.get("image_grasp"), bool(a["success"])), ATTEMPT_PX)
                attempts.append({**{k: a[k] for k in ("attempt", "success", "target", "objects_cleared",
                                                       "knocked_off", "max_push_m")},
                                 "verdict": _verdict(a), "image": key})
            scenes.append({"scene": r["scene"], "objects": r["objects"], "stop": r.get("stop"), "cleared": r.get("cleared"),
                           "attempts": attempts})
        runs.append({"folder": str(folder), "summary": s, "chart": chart, "scenes": scenes})
    pairs = []
    for a, b in combinations(range(len(folders)), 2):
        try:
            pairs.append({"a": a, "b": b, **compare_clutter(folders[a], folders[b], allow_partial=True,
                                                           allow_crashed=True)})
        except BenchError as exc:
            pairs.append({"a": a, "b": b, "error": str(exc)})
    title = " vs ".join(r["summary"]["policy"] for r in runs)
    return {"title": f"graspbench clutter report: {title}", "runs": runs, "pairs": pairs, "images": images}


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _summary_lines(s: dict) -> list[str]:
    return [f"- grasp success: {s['successes']}/{s['attempts']} attempts ({_pct(s['success_rate'])}, 95% CI "
            f"{_pct(s['success_ci95'][0])}-{_pct(s['success_ci95'][1])})",
            f"- declutter: {s['cleared']}/{s['objects']} objects ({_pct(s['declutter_rate'])}, 95% CI "
            f"{_pct(s['declutter_ci95'][0])}-{_pct(s['declutter_ci95'][1])}) over {s['scenes']} scenes",
            f"- first attempt: {s['first_attempt_successes']}/{s['scenes']}; attempts per cleared object: "
            + (f"{s['attempts_per_cleared_object']:.2f}" if s["attempts_per_cleared_object"] else "-"),
            f"- double picks {s['double_picks']}, knocked off {s['knocked_off']}, privileged "
            f"{'yes' if s.get('privileged') else 'no'}"]


def _pair_line(p: dict, runs: list[dict]) -> str:
    a, b = runs[p["a"]]["summary"]["policy"], runs[p["b"]]["summary"]["policy"]
    if "error" in p:
        return f"{a} vs {b}: not paired ({p['error']})"
    f, d = p["first_attempt"], p["declutter"]
    return (f"{a} vs {b}, {p['scenes']} shared scenes: first attempt {f['a']} vs {f['b']} (discordant "
            f"{f['only_a']}:{f['only_b']}, exact McNemar p = {f['p_value']:.3g}); declutter on the {d['scenes']} scenes both "
            f"finished at rest {_pct(d['a'])} vs {_pct(d['b'])} (sign-flip p = {d['p_value']:.3g})")


def to_markdown(c: dict) -> str:
    lines = [f"# {c['title']}", ""]
    if c["pairs"]:
        lines += ["## Paired on the same scenes", ""] + [f"- {_pair_line(p, c['runs'])}" for p in c["pairs"]] + [""]
    for run in c["runs"]:
        s = run["summary"]
        lines += [f"## {s['policy']} on {s['objects_set']} ({s['scene_kind']}, {s['objects_per_scene']} objects, "
                  f"{s['robot']})", "", f"`{run['folder']}`", ""] + _summary_lines(s) + \
                 ["", f"![failure reasons]({FILES_DIR}/{run['chart']})", ""]
        for sc in run["scenes"]:
            lines += [f"### Scene {sc['scene']}: {', '.join(sc['objects'])} (stop: {sc['stop']}, cleared "
                      f"{sc['cleared']})", ""]
            for a in sc["attempts"]:
                lines.append(f"- attempt {a['attempt']} at {a['target'] or '-'}: {a['verdict']}")
                if a["image"]:
                    lines.append(f"  ![scene {sc['scene']} attempt {a['attempt']}]({FILES_DIR}/{a['image']})")
            lines.append("")
    return "\n".join(lines)


def to_html(c: dict) -> str:
    def img(key: str | None, alt: str) -> str:
        if key is None:
            return ""
        mime = "image/png" if key.endswith(".png") else "image/jpeg"
        return f'<img alt="{html.escape(alt)}" src="data:{mime};base64,{base64.b64encode(c["images"][key]).decode()}">'

    out = ["<!doctype html><html><head><meta charset='utf-8'>", f"<title>{html.escape(c['title'])}</title>",
           "<style>body{font-family:system-ui,sans-serif;margin:2em;max-width:1200px}.scene{display:flex;"
           "flex-wrap:wrap;gap:10px}.att{width:204px;font-size:12px}.ok{color:#070}.fail{color:#b00}</style>",
           "</head><body>", f"<h1>{html.escape(c['title'])}</h1>"]
    if c["pairs"]:
        out += ["<h2>Paired on the same scenes</h2><ul>"] + \
               [f"<li>{html.escape(_pair_line(p, c['runs']))}</li>" for p in c["pairs"]] + ["</ul>"]
    for run in c["runs"]:
        s = run["summary"]
        out += [f"<h2>{html.escape(s['policy'])} on {html.escape(s['objects_set'])} ({s['scene_kind']}, "
                f"{s['objects_per_scene']} objects, {s['robot']})</h2>", "<ul>"] + \
               [f"<li>{html.escape(x[2:])}</li>" for x in _summary_lines(s)] + ["</ul>", img(run["chart"], "failures")]
        for sc in run["scenes"]:
            out.append(f"<h3>Scene {sc['scene']}: {html.escape(', '.join(sc['objects']))} (stop: {sc['stop']}, "
                       f"cleared {sc['cleared']})</h3><div class='scene'>")
            for a in sc["attempts"]:
                cls = "ok" if a["success"] else "fail"
                out.append(f"<div class='att'>{img(a['image'], str(a['attempt']))}<br>attempt {a['attempt']} at "
                           f"{html.escape(str(a['target']))}: <span class='{cls}'>{html.escape(a['verdict'])}</span></div>")
            out.append("</div>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def write_clutter_report(folders: list[Path], out: Path) -> tuple[Path, Path]:
    c = clutter_content([Path(f) for f in folders])
    out = Path(out)
    (out / FILES_DIR).mkdir(parents=True, exist_ok=True)
    for key, data in c["images"].items():
        (out / FILES_DIR / key).write_bytes(data)
    md, page = out / "report.md", out / "report.html"
    md.write_text(to_markdown(c))
    page.write_text(to_html(c))
    return md, page
