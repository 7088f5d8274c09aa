"""Produce the decompositions that ship in assets/ (`make assets`), so benchmarks never run CoACD."""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from tqdm import tqdm

from bench.errors import MeshError
from bench.objects.asset import SHIPPED_DECOMPOSITIONS, prepare_mesh
from bench.objects.decompose import DecompConfig, cache_key, run_coacd, save_hulls
from bench.objects.normalize import NormalizeConfig
from bench.objects.sets import ObjectSpec


def _ship_one(spec: ObjectSpec, ncfg: NormalizeConfig, dcfg: DecompConfig, out: Path) -> tuple[str, str]:
    try:
        mesh, pieces, _, _ = prepare_mesh(spec, ncfg)
    except MeshError as exc:
        return spec.id, f"rejected: {exc.problem}"
    if pieces:
        return spec.id, "skipped: the file is made of convex pieces"
    target = out / f"{cache_key(mesh, dcfg)}.npz"
    if target.is_file():
        return spec.id, "up to date"
    dec = run_coacd(mesh, dcfg)
    save_hulls(target, dec)
    return spec.id, f"{dec.method}, {len(dec.hulls)} hulls" + (f" ({dec.note})" if dec.note else "")


def ship_decompositions(specs: list[ObjectSpec], workers: int = 2, out: Path = SHIPPED_DECOMPOSITIONS,
                        ncfg: NormalizeConfig | None = None, dcfg: DecompConfig | None = None) -> dict[str, str]:
    ncfg, dcfg = ncfg or NormalizeConfig(), dcfg or DecompConfig()
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, str] = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_ship_one, s, ncfg, dcfg, out) for s in specs]
        for fut in tqdm(as_completed(futures), total=len(futures), desc="decompose", file=sys.stderr):
            oid, status = fut.result()
            results[oid] = status
            tqdm.write(f"{oid}: {status}", file=sys.stderr)
    return dict(sorted(results.items()))
