"""A new user's first run, through the path they take: the `bench` entry point, the default
worker count, a fresh GRASPBENCH_CACHE and a folder of their own meshes (which need CoACD).

The rest of the suite shares one session cache (conftest.py), so after its first test every
decomposition is cached, and a run in workers never starts CoACD: that is how a crash of
every new mesh folder in workers went unseen. Every test here starts from an empty cache.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
import trimesh

from bench.cli import main
from bench.sim.scene import scene_seed

BAD_POLICY = '''
import os, signal
from policies.baselines import MaskCentroid

class Segfault(MaskCentroid):
    """Kills its own worker on the trial whose scene seed is `seed`."""
    def __init__(self, seed: int = 0):
        self.bad, self.seed = int(seed), None
    def reset(self, seed):
        self.seed = seed
    def plan(self, obs):
        if self.seed == self.bad:
            os.kill(os.getpid(), signal.SIGSEGV)
        return super().plan(obs)
'''


def _bench() -> list[str]:
    """The console script pip installed beside this Python (what a user types), else -m."""
    script = Path(sys.executable).with_name("bench")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "bench"]


def _cli(*args: str, cache: Path, extra_path: Path | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "GRASPBENCH_CACHE": str(cache)}
    if extra_path is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(extra_path), env.get("PYTHONPATH", "")])
    return subprocess.run([*_bench(), *args], capture_output=True, text=True, env=env, timeout=600)


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> Path:
    """Two meshes no cache has seen: a 4 x 10 x 5 cm box and a 3 cm radius cylinder."""
    folder = tmp_path_factory.mktemp("my_meshes")
    trimesh.creation.box(extents=[0.04, 0.10, 0.05]).export(folder / "box.stl")
    trimesh.creation.cylinder(radius=0.03, height=0.08, sections=24).export(folder / "cylinder.stl")
    return folder


RUN = ("--policy", "centroid", "--units", "m", "--poses", "2")


@pytest.fixture(scope="module")
def first_run(meshes, tmp_path_factory) -> tuple[Path, Path]:
    """`bench run` on the new meshes with the default workers and an empty cache."""
    cache, out = tmp_path_factory.mktemp("cache"), tmp_path_factory.mktemp("runs") / "default"
    r = _cli("run", *RUN, "--objects", str(meshes), "--out", str(out), cache=cache)
    assert r.returncode == 0, r.stderr
    assert "CoACD: decomposing" in r.stderr  # the cache really was cold
    return out, cache


def _trials(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()]


def test_own_meshes_on_a_cold_cache_run_in_workers_as_in_process(first_run, meshes, tmp_path):
    out, _ = first_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 4 and summary["crashed"] == 0
    assert not [t for t in _trials(out) if t["reason"] == "crashed"]
    serial = tmp_path / "serial"
    r = _cli("run", *RUN, "--objects", str(meshes), "--out", str(serial), "--workers", "0", cache=tmp_path / "cache")
    assert r.returncode == 0, r.stderr
    assert (out / "trials.jsonl").read_bytes() == (serial / "trials.jsonl").read_bytes()


def _damage(cache: Path) -> int:
    """Truncate half the cache's files and flip a byte in the middle of the others."""
    files = sorted(p for p in cache.rglob("*") if p.is_file() and not p.name.endswith(".lock"))
    for i, path in enumerate(files):
        data = bytearray(path.read_bytes())
        if i % 2:
            path.write_bytes(bytes(data[: len(data) // 2]))
        elif data:
            data[len(data) // 2] ^= 0xFF
            path.write_bytes(bytes(data))
    return len(files)


def test_a_damaged_cache_is_rebuilt_and_gives_the_same_trials(first_run, meshes, tmp_path):
    out, cache = first_run
    kinds = {p.relative_to(cache).parts[0] for p in cache.rglob("*") if p.is_file() and not p.name.endswith(".lock")}
    built = {"native"} if shutil.which("cc") or shutil.which("gcc") else set()  # the compiled trial loop
    assert kinds == {"alone", "coacd", "meshes", "models", "prepared", "scenes", "views"} | built  # every kind of entry is damaged below
    models = sorted(cache.rglob("*.mjb"))
    foreign = models[1].read_bytes()
    damaged = _damage(cache)
    models[0].write_bytes(foreign)  # and one holds another entry's (whole) file: not its own, so not used
    again = tmp_path / "again"
    r = _cli("run", *RUN, "--objects", str(meshes), "--out", str(again), cache=cache)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert r.stderr.count("rebuilding it") == damaged and "another entry's file" in r.stderr
    assert (again / "trials.jsonl").read_bytes() == (out / "trials.jsonl").read_bytes()


def test_a_worker_killed_by_its_policy_is_a_harness_fault_not_a_failure(first_run, meshes, tmp_path, capsys):
    out, _ = first_run
    (tmp_path / "segfault_policy.py").write_text(BAD_POLICY)
    victim = ("box.stl", 1)
    seed = scene_seed(0, *victim)
    bad = tmp_path / "bad"
    r = _cli("run", "--policy", "segfault_policy:Segfault", "--policy-opt", f"seed={seed}", *RUN[2:],
             "--objects", str(meshes), "--out", str(bad), cache=tmp_path / "cache", extra_path=tmp_path)
    assert r.returncode == 3, r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "1 of 4 trials crashed" in errors[0] and str(bad / "trials.jsonl") in errors[0]
    trials = _trials(bad)
    crashed = [t for t in trials if t["reason"] == "crashed"]
    assert [(t["object"], t["pose"]) for t in crashed] == [victim] and "SIGSEGV" in crashed[0]["detail"]
    good = {(t["object"], t["pose"]): (t["success"], t["reason"]) for t in _trials(out)}
    for t in trials:
        if t not in crashed:  # every other trial is intact
            assert (t["success"], t["reason"]) == good[(t["object"], t["pose"])]
    summary = json.loads((bad / "summary.json").read_text())
    assert summary["trials"] == 3 and summary["crashed"] == 1 and "crashed" not in summary["failures"]
    assert summary["successes"] == sum(t["success"] for t in trials)
    assert summary["per_object"]["box.stl"]["trials"] == 1
    # gate and compare (they read files only: run here, through the same main()) refuse it,
    # unless told to leave the crashed scene out
    for verb in (["gate", str(bad), "--baseline", str(out)], ["compare", str(bad), str(out)]):
        assert main(verb) == 2 and "--allow-crashed" in capsys.readouterr().err
        assert main([*verb, "--allow-crashed"]) == 0
        assert ("same 3 scenes" if verb[0] == "gate" else "3 paired trials") in capsys.readouterr().out


def test_own_meshes_on_a_cold_cache_label_and_evaluate(meshes, tmp_path):
    data = tmp_path / "data"
    args = ("--objects", str(meshes), "--units", "m", "--scenes-per-object", "1", "--candidates", "4")
    r = _cli("dataset", *args, "--out", str(data), cache=tmp_path / "cache")
    assert r.returncode == 0, r.stderr
    stats = json.loads((data / "generation_stats.json").read_text())
    assert stats["this_run"]["crashed"] == 0
    assert len(list(data.rglob("*_grasps.txt"))) == 2
    serial = tmp_path / "serial"
    r = _cli("dataset", *args, "--out", str(serial), "--workers", "0", cache=tmp_path / "cache0")
    assert r.returncode == 0, r.stderr
    assert (data / "scenes.jsonl").read_bytes() == (serial / "scenes.jsonl").read_bytes()
    r = _cli("eval-rect", "--data", str(data), "--split", "all", "--out", str(tmp_path / "rect"),
             cache=tmp_path / "cache_rect")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "rect" / "summary.json").read_text())["crashed"] == 0


def _result_files(out: Path) -> dict[str, bytes]:
    names = ["trials.jsonl", "summary.json", "per_object.md", "per_object.csv", "config.json"]
    files = {n: (out / n).read_bytes() for n in names}
    files.update({f"observations/{p.name}": p.read_bytes() for p in sorted((out / "observations").iterdir())})
    return files


def test_ray_workers_decompose_new_meshes_on_a_cold_cache_and_write_the_same_files(first_run, meshes, tmp_path):
    pytest.importorskip("ray")
    out, _ = first_run
    r = _cli("run", *RUN, "--objects", str(meshes), "--out", str(tmp_path / "ray"), "--backend", "ray",
             cache=tmp_path / "cache")
    assert r.returncode == 0, r.stderr
    assert _result_files(tmp_path / "ray") == _result_files(out)


def test_bench_assets_decomposes_in_workers_and_once_per_mesh(meshes, tmp_path, monkeypatch):
    from bench.execution import ExecConfig
    from bench.objects.sets import resolve_set
    from bench.objects.ship import ship_decompositions

    monkeypatch.setenv("GRASPBENCH_CACHE", str(tmp_path / "cache"))
    specs = resolve_set(str(meshes), "m")
    twin = [*specs, replace(specs[0], id="box_again")]  # the same mesh twice
    results = ship_decompositions(twin, execution=ExecConfig(workers=2), out=tmp_path / "assets", show_progress=False)
    assert all(s.startswith("coacd") or s == "up to date" for s in results.values()), results
    assert sorted(results.values()).count("up to date") == 1  # the twin waited for the first, then read it
    assert len(list((tmp_path / "assets").glob("*.npz"))) == 2


DECOMPOSE_ONE = '''
import sys, time
from pathlib import Path
import trimesh
from bench.objects.decompose import DecompConfig, decompose
go = Path(sys.argv[1])
Path(sys.argv[3]).touch()  # ready
while not go.exists():
    time.sleep(0.005)
mesh = trimesh.load(sys.argv[2])
dec, source = decompose(mesh, DecompConfig())
print(source, sum(h.sum() for h in dec.hulls))
'''


def test_two_processes_needing_one_decomposition_run_coacd_once(tmp_path):
    mesh = trimesh.creation.annulus(r_min=0.02, r_max=0.04, height=0.03, sections=32)
    mesh.export(tmp_path / "ring.stl")
    go = tmp_path / "go"
    env = {**os.environ, "GRASPBENCH_CACHE": str(tmp_path / "cache")}
    ready = [tmp_path / f"ready{i}" for i in range(2)]
    procs = [subprocess.Popen([sys.executable, "-c", DECOMPOSE_ONE, str(go), str(tmp_path / "ring.stl"), str(r)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for r in ready]
    deadline = time.monotonic() + 120
    while not all(r.exists() for r in ready) and time.monotonic() < deadline:
        time.sleep(0.01)
    go.touch()  # both start at once
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    sources = sorted(o.split()[0] for o, _ in outs)
    assert sources == ["cache", "computed"]
    assert len({o.split()[1] for o, _ in outs}) == 1  # the same hulls
    assert sum("CoACD: decomposing" in e for _, e in outs) == 1


def test_an_unusable_cache_folder_is_one_line(tmp_path):
    (tmp_path / "file").write_text("in the way")
    r = _cli("run", "--objects", "shapes", "--limit", "1", "--poses", "1", "--out", str(tmp_path / "out"),
             cache=tmp_path / "file" / "cache")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        (f"error: the cache folder {tmp_path / 'file' / 'cache'} (GRASPBENCH_CACHE) cannot be created (Not a directory); "
        "set GRASPBENCH_CACHE to a writable folder")]
