"""Produce the decompositions that ship in assets/ (`make assets`), so benchmarks never run CoACD."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from bench.cache import entry_lock
from bench.errors import MeshError
from bench.execution import ExecConfig, Task, UnitResult, execute, progress_bar
from bench.objects.asset import SHIPPED_DECOMPOSITIONS, prepare_mesh
from bench.objects.decompose import DecompConfig, cache_key, load_hulls, run_coacd, save_hulls
from bench.objects.normalize import NormalizeConfig
from bench.objects.sets import ObjectSpec


def ship_one(spec: ObjectSpec, ncfg: NormalizeConfig, dcfg: DecompConfig, out: Path) -> str:
    try:
        mesh, pieces, _, _ = prepare_mesh(spec, ncfg)
    except MeshError as exc:
        return f"rejected: {exc.problem}"
    if pieces:
        return "skipped: the file is made of convex pieces"
    target = out / f"{cache_key(mesh, dcfg)}.npz"
    with entry_lock(target):  # two objects of the same mesh: one CoACD run, the other waits for it
        if _readable(target):
            return "up to date"
        dec = run_coacd(mesh, dcfg)
        save_hulls(target, dec)
    return f"{dec.method}, {len(dec.hulls)} hulls" + (f" ({dec.note})" if dec.note else "")


def _readable(path: Path) -> bool:
    try:
        load_hulls(path)
    except Exception:  # missing, or damaged: made again
        return False
    return True


@dataclass
class ShipJob:
    """`bench assets`' work for bench.execution: one task and one unit per object."""
    out: Path
    ncfg: NormalizeConfig = field(default_factory=NormalizeConfig)
    dcfg: DecompConfig = field(default_factory=DecompConfig)
    name: str = "decompose"

    def setup(self) -> None:
        pass

    def open(self, task: Task) -> None:
        return None

    def run(self, ctx: None, task: Task, unit: int) -> UnitResult:
        status = ship_one(task.payload, self.ncfg, self.dcfg, self.out)
        return UnitResult({"object": task.key, "pose": unit, "status": status}, messages=[f"{task.key}: {status}"])

    def crashed(self, task: Task, unit: int, detail: str) -> UnitResult:
        return UnitResult({"object": task.key, "pose": unit, "status": f"crashed: {detail}"})


def ship_decompositions(specs: list[ObjectSpec], execution: ExecConfig | None = None,
                        out: Path = SHIPPED_DECOMPOSITIONS, ncfg: NormalizeConfig | None = None,
                        dcfg: DecompConfig | None = None, show_progress: bool = True) -> dict[str, str]:
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    job = ShipJob(out, ncfg or NormalizeConfig(), dcfg or DecompConfig())
    results: dict[str, str] = {}
    bar = progress_bar(len(specs), 0, job.name, "object", show_progress)
    try:
        execute(job, [Task(s.id, s, (0,)) for s in specs], execution or ExecConfig(workers=2),
                lambda task, unit, res: results.__setitem__(task.key, res.record["status"]), bar)
    finally:
        bar.close()
    return dict(sorted(results.items()))
