"""The shared executor: the same files for any number of workers and for Ray; crashed, hung
and slow units; interrupted multi-worker runs."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.engine.benchmark import RunConfig, run_benchmark
from bench.execution import ExecConfig, RunFolder, Task, UnitResult, execute

RESULT_FILES = ("trials.jsonl", "summary.json", "per_object.md", "per_object.csv", "config.json")
SMALL = RunConfig(policy="centroid", objects="shapes", poses=2, limit=3, robot="floating")

# Policies that misbehave on the trials whose scene seed is `seed` (several: comma-separated; shapes, run seed 0).
MISBEHAVING = '''
import os, signal, time
from pathlib import Path
from policies.baselines import MaskCentroid

class Bad(MaskCentroid):
    def __init__(self, how: str = "segfault", seed: str = "0", marker: str = ""):
        self.how, self.bad, self.marker, self.seed = how, {int(s) for s in str(seed).split(",")}, marker, None
    def reset(self, seed):
        self.seed = seed
    def plan(self, obs):
        if self.seed in self.bad and not (self.marker and Path(self.marker).exists()):
            if self.marker:
                Path(self.marker).touch()  # misbehave on the first try only
            if self.how == "segfault":
                os.kill(os.getpid(), signal.SIGSEGV)
            if self.how == "hang":  # a hang no alarm can end (as in C code)
                signal.signal(signal.SIGALRM, signal.SIG_IGN)
                while True:
                    time.sleep(1)
            if self.how == "slow":
                time.sleep(1.5)
            if self.how == "raise":
                raise RuntimeError("boom")
        return super().plan(obs)

class DiesInWorkers(MaskCentroid):
    """Kills every worker process while it sets up the job (loads the policy)."""
    def __init__(self):
        import multiprocessing
        if multiprocessing.current_process().name.startswith("bench-worker"):
            os.kill(os.getpid(), signal.SIGKILL)
'''


def _files(out: Path, names=RESULT_FILES) -> dict[str, bytes]:
    got = {n: (out / n).read_bytes() for n in names}
    obs = out / "observations"
    if obs.is_dir():
        got.update({f"observations/{p.name}": p.read_bytes() for p in sorted(obs.iterdir())})
    return got


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    run_benchmark(SMALL, out, show_progress=False)
    return out


def test_one_worker_two_workers_and_in_process_write_the_same_files(in_process, tmp_path):
    for n in (1, 2):
        run_benchmark(SMALL, tmp_path / f"w{n}", show_progress=False, execution=ExecConfig(workers=n))
        assert _files(tmp_path / f"w{n}") == _files(in_process), f"{n} workers"
    timings = json.loads((tmp_path / "w2" / "timings.json").read_text())
    assert timings["this_run"]["execution"]["workers"] == 2 and timings["timing_means_s"]["settle"] > 0
    lines = (tmp_path / "w2" / "timings.jsonl").read_text().splitlines()
    assert len(lines) == 6 and all("timings" in json.loads(x) for x in lines)


# Ray gives the same files too: tests/test_first_run.py (on a cold cache, through the CLI).


def _trials(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()]


@pytest.fixture()
def bad_policy(tmp_path, monkeypatch):
    (tmp_path / "bad_policy.py").write_text(MISBEHAVING)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    return "bad_policy:Bad"


def _victim(in_process: Path) -> dict:
    return _trials(in_process)[1]  # the first object's second pose


def _run_bad(in_process, tmp_path, how: str, marker: bool, **exec_opts) -> tuple[list[dict], dict]:
    victim = _victim(in_process)
    opts = {"how": how, "seed": str(victim["scene_seed"])}
    if marker:
        opts["marker"] = str(tmp_path / "tried")
    cfg = RunConfig(**{**SMALL.__dict__, "policy": "bad_policy:Bad", "policy_options": opts})
    summary = run_benchmark(cfg, tmp_path / how, show_progress=False, execution=ExecConfig(workers=2, **exec_opts))
    return _trials(tmp_path / how), summary


def _same_outcomes(a: list[dict], b: list[dict]) -> bool:
    return [(t["object"], t["pose"], t.get("success"), t.get("reason")) for t in a] == \
        [(t["object"], t["pose"], t.get("success"), t.get("reason")) for t in b]


def test_a_segfaulting_worker_is_replaced_and_its_trial_retried_once_then_crashed(in_process, tmp_path, bad_policy):
    victim = _victim(in_process)
    trials, summary = _run_bad(in_process, tmp_path, "segfault", marker=False)
    crashed = [t for t in trials if t.get("reason") == "crashed"]
    assert [(t["object"], t["pose"]) for t in crashed] == [(victim["object"], victim["pose"])]
    assert "SIGSEGV" in crashed[0]["detail"] and summary["crashed"] == 1 and "crashed" not in summary["failures"]
    assert summary["trials"] == 5 and summary["crashed_units"][0]["pose"] == victim["pose"]
    others = [t for t in trials if t is not crashed[0]]
    assert _same_outcomes(others, [t for t in _trials(in_process) if t["scene_seed"] != victim["scene_seed"]])
    this_run = json.loads((tmp_path / "segfault" / "timings.json").read_text())["this_run"]
    assert this_run["retried"] == 1 and this_run["crashed"] == 1 and this_run["replaced_workers"] == 2


def test_a_worker_that_dies_inside_its_first_units_crashes_those_units_not_the_run(in_process, tmp_path, bad_policy):
    """Segfaults on the first scene and on every other one: before any unit has finished, each
    death is still that unit's (the worker had confirmed it), not a worker that failed to start."""
    expected = _trials(in_process)
    victims = [t["scene_seed"] for t in expected[0::2]]
    cfg = RunConfig(**{**SMALL.__dict__, "policy": "bad_policy:Bad",
                       "policy_options": {"how": "segfault", "seed": ",".join(map(str, victims))}})
    summary = run_benchmark(cfg, tmp_path / "run", show_progress=False, execution=ExecConfig(workers=2))
    trials = _trials(tmp_path / "run")
    crashed = [t for t in trials if t.get("reason") == "crashed"]
    assert sorted(t["scene_seed"] for t in crashed) == sorted(victims) and summary["crashed"] == len(victims)
    assert all("SIGSEGV" in t["detail"] for t in crashed)
    assert _same_outcomes([t for t in trials if t["scene_seed"] not in victims],
                          [t for t in expected if t["scene_seed"] not in victims])
    this_run = json.loads((tmp_path / "run" / "timings.json").read_text())["this_run"]
    assert this_run["replaced_workers"] == 2 * len(victims)  # each tried twice, never given back unrecorded


def test_a_worker_that_cannot_start_stops_the_run_with_one_error(tmp_path, bad_policy):
    """Only a worker that dies before it confirms a unit is a start failure: nothing is recorded."""
    from bench.errors import BenchError

    cfg = RunConfig(**{**SMALL.__dict__, "policy": "bad_policy:DiesInWorkers"})
    with pytest.raises(BenchError, match="die before they start a unit"):
        run_benchmark(cfg, tmp_path / "run", show_progress=False, execution=ExecConfig(workers=1))
    assert not (tmp_path / "run" / "trials.jsonl").exists() or not _trials(tmp_path / "run")


def test_a_crash_on_the_first_try_only_leaves_no_trace(in_process, tmp_path, bad_policy):
    trials, _ = _run_bad(in_process, tmp_path, "segfault", marker=True)
    assert (tmp_path / "tried").exists()  # it did crash once
    assert _same_outcomes(trials, _trials(in_process))


def test_a_hung_worker_is_killed_and_replaced(in_process, tmp_path, bad_policy):
    victim = _victim(in_process)
    t0 = time.monotonic()
    # 8 s: a healthy unit here takes under a second, and a machine busy with other work (a training job beside the
    # suite) must not make one look hung; the hung unit is tried twice, so the run still ends well under a minute.
    trials, _ = _run_bad(in_process, tmp_path, "hang", marker=False, unit_time_limit_s=8.0)
    crashed = [t for t in trials if t.get("reason") == "crashed"]
    assert [t["scene_seed"] for t in crashed] == [victim["scene_seed"]] and "hung" in crashed[0]["detail"]
    assert len(trials) == 6 and time.monotonic() - t0 < 60


def test_a_slow_plan_fails_its_trial_only(in_process, tmp_path, bad_policy):
    victim = _victim(in_process)
    cfg = RunConfig(**{**SMALL.__dict__, "policy": "bad_policy:Bad", "plan_time_limit_s": 0.5,
                       "policy_options": {"how": "slow", "seed": str(victim["scene_seed"])}})
    run_benchmark(cfg, tmp_path / "slow", show_progress=False)
    trials = _trials(tmp_path / "slow")
    slow = [t for t in trials if t["reason"] == "policy_error"]
    assert [t["scene_seed"] for t in slow] == [victim["scene_seed"]] and "0.5 s limit" in slow[0]["detail"]
    assert _same_outcomes([t for t in trials if t not in slow],
                          [t for t in _trials(in_process) if t["scene_seed"] != victim["scene_seed"]])


# The interrupted run: long enough (21 trials of about a tenth of a second after the first) that
# the signal lands mid-run even when the machine is slow to deliver it.
LONGER = RunConfig(**{**SMALL.__dict__, "poses": 3, "limit": 7})


@pytest.fixture(scope="module")
def longer_in_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("longer")
    run_benchmark(LONGER, out, show_progress=False)
    return out


def _bench_run(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "bench", "run", "--policy", "centroid", "--objects", "shapes", "--poses",
            str(LONGER.poses), "--limit", str(LONGER.limit), "--robot", "floating", "--out", str(out), *extra]


def _wait_for_lines(path: Path, n: int, proc: subprocess.Popen, timeout: float = 180) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if path.is_file() and len(path.read_text().splitlines()) >= n:
            return
        time.sleep(0.02)
    raise AssertionError(f"{path} never reached {n} lines")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_an_interrupted_multi_worker_run_resumes_to_the_same_files(longer_in_process, tmp_path, sig):
    out = tmp_path / "run"
    cmd = _bench_run(out, "--workers", "2")
    # its own process group, so that SIGINT reaches the workers too, as Ctrl-C in a terminal does
    # Ctrl-C's default in the child even when these tests run as a background job (a shell starts
    # those ignoring SIGINT, and the child would inherit that)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    _wait_for_lines(out / "trials.jsonl", 1, proc)
    os.killpg(proc.pid, sig) if sig == signal.SIGINT else os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    assert len((out / "trials.jsonl").read_text().splitlines()) < LONGER.poses * LONGER.limit  # it really was interrupted
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and b"Traceback" not in err and b"resume" in err
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert _files(out) == _files(longer_in_process)


class _Squares:
    """A tiny job: unit u of task k is k * 10 + u squared; task 'boom' raises on unit 1."""
    name = "squares"

    def setup(self) -> None:
        self.opened: list[str] = []

    def open(self, task: Task) -> str:
        self.opened.append(task.key)
        return task.key

    def run(self, ctx: str, task: Task, unit: int) -> UnitResult:
        if task.key == "boom" and unit == 1:
            raise ValueError("unit 1 is bad")
        return UnitResult({"object": task.key, "pose": unit, "value": (int(task.payload) * 10 + unit) ** 2})

    def crashed(self, task: Task, unit: int, detail: str) -> UnitResult:
        return UnitResult({"object": task.key, "pose": unit, "crashed": detail})


def test_a_unit_that_raises_is_retried_once_then_recorded_and_each_object_is_opened_once(tmp_path):
    job = _Squares()
    tasks = [Task("a", 1, (0, 1, 2)), Task("boom", 2, (0, 1, 2)), Task("c", 3, (0, 1))]
    got: list[dict] = []
    stats = execute(job, tasks, ExecConfig(workers=0), lambda t, u, r: got.append(r.record))
    assert stats.retried == 1 and stats.crashed == 1
    assert {(r["object"], r["pose"]): r.get("value", r.get("crashed")) for r in got} == {
        ("a", 0): 100, ("a", 1): 121, ("a", 2): 144, ("boom", 0): 400, ("boom", 1): "ValueError: unit 1 is bad "
        f"({Path(__file__).name}:{_Squares.run.__code__.co_firstlineno + 2})", ("boom", 2): 484, ("c", 0): 900,
        ("c", 1): 961}
    # models are built once per object, plus once again after the unit that raised
    assert job.opened == ["a", "boom", "boom", "boom", "c"]


def test_the_run_folder_refuses_another_config_and_drops_a_cut_line(tmp_path):
    ident = lambda c: {k: v for k, v in c.items() if k != "limit"}  # noqa: E731
    folder = RunFolder(tmp_path, {"seed": 1, "limit": 2}, ident, records="r.jsonl")
    assert folder.open() == set()
    folder.append({"object": "b", "pose": 0})
    folder.append({"object": "a", "pose": 1})
    folder.close()
    with (tmp_path / "r.jsonl").open("a") as fh:
        fh.write('{"object": "a", "po')  # killed mid-line
    again = RunFolder(tmp_path, {"seed": 1, "limit": 5}, ident, records="r.jsonl")
    assert again.open() == {("b", 0), ("a", 1)}
    assert again.finalize([("a", 0), ("a", 1), ("b", 0)]) == [{"object": "a", "pose": 1}, {"object": "b", "pose": 0}]
    assert (tmp_path / "r.jsonl").read_text() == '{"object": "a", "pose": 1}\n{"object": "b", "pose": 0}\n'
    from bench.errors import BenchError

    with pytest.raises(BenchError, match="another config"):
        RunFolder(tmp_path, {"seed": 2, "limit": 2}, ident, records="r.jsonl").open()
    # a key added to the config later, at its default, is the same config
    assert RunFolder(tmp_path, {"seed": 1, "limit": 2, "new": 0}, ident, records="r.jsonl").open()


def test_a_cached_settled_scene_is_the_scene_settling_gives(tmp_path, monkeypatch):
    from bench.objects.asset import build_object
    from bench.objects.sets import resolve_set
    from bench.sim.scene import SceneConfig, build_scene_model, make_scene
    from bench.sim.scene_cache import scene_key, settled_scene

    monkeypatch.setenv("GRASPBENCH_CACHE", str(tmp_path))
    obj = build_object(resolve_set("shapes")[0])
    cfg = SceneConfig()
    _, model = build_scene_model(obj, cfg)
    fresh = make_scene(obj, 3, cfg, model)
    first = settled_scene(obj, 3, cfg, model, scene_key(obj, cfg))  # settles and stores
    assert len(list((tmp_path / "scenes").rglob("*.json"))) == 1
    again = settled_scene(obj, 3, cfg, model, scene_key(obj, cfg))  # reads
    for s in (first, again):
        assert s.object_pos.tobytes() == fresh.object_pos.tobytes()
        assert s.object_quat.tobytes() == fresh.object_quat.tobytes() and s.attempts == fresh.attempts
    other = settled_scene(obj, 4, cfg, model, scene_key(obj, cfg))  # another seed is another entry
    assert len(list((tmp_path / "scenes").rglob("*.json"))) == 2 and other.object_pos.tobytes() != fresh.object_pos.tobytes()


def test_a_shared_planner_in_the_parent_plans_for_every_worker(in_process, tmp_path):
    run_benchmark(SMALL, tmp_path / "shared", show_progress=False, execution=ExecConfig(workers=2),
                  shared_planner=True)
    assert _files(tmp_path / "shared") == _files(in_process)
    stats = json.loads((tmp_path / "shared" / "timings.json").read_text())["this_run"]["shared_planner"]
    assert stats["requests"] == 6 and 1 <= stats["batches"] <= 6


def test_ddnet_plans_a_batch_as_it_plans_each_image():
    from bench.measure.plan_latency import observations
    from bench.policy import load_policy

    policy = load_policy("ddnet")
    obs = observations("shapes", 2)
    one_by_one = [policy.plan(o) for o in obs]
    batched = policy.plan_batch(obs, [0, 0])
    for a, b in zip(one_by_one, batched):
        assert len(a) == len(b) and len(a) > 0
        for ga, gb in zip(a, b):
            assert abs(ga.p1[0] - gb.p1[0]) < 1e-2 and abs(ga.p2[1] - gb.p2[1]) < 1e-2


# --- workers started before their job (bench.cli prestarts them for every simulating verb) ---
def _raise_on_load():
    raise ValueError("this job cannot be loaded here")


class _LoadsNowhere:
    """A job whose unpickling fails in the worker: what a prestarted worker must report."""

    def __reduce__(self):
        return (_raise_on_load, ())


def test_prestarted_workers_take_the_job_and_write_the_same_files(in_process, tmp_path):
    import functools
    import multiprocessing

    from bench.cli import warm_up_worker
    from bench.execution import backends

    backends.prestart_workers(2, functools.partial(warm_up_worker, "run", "centroid"))
    pids = {p.pid for _, p in backends._PRESTARTED}
    try:
        run_benchmark(SMALL, tmp_path / "run", show_progress=False, execution=ExecConfig(workers=2))
    finally:
        backends.discard_prestarted()
    assert _files(tmp_path / "run") == _files(in_process)
    used = {json.loads(x)["worker_pid"] for x in (tmp_path / "run" / "timings.jsonl").read_text().splitlines()}
    assert used == pids  # both units' workers were the prestarted ones
    assert not multiprocessing.active_children()


def test_a_prestarted_worker_that_cannot_load_the_job_says_why():
    from bench.execution import backends

    backends.prestart_workers(1)
    backend = backends.LocalBackend(_LoadsNowhere(), None)
    try:
        worker = backend.spawn(0)
        outcomes = backend.wait([worker], 60)
    finally:
        backend.shutdown()
        backends.discard_prestarted()
    assert [(o.kind, "cannot be loaded here" in o.detail) for _, o in outcomes] == [("fatal", True)]


def test_the_cli_ends_the_prestarted_workers_no_run_took(tmp_path, capsys):
    """A run refused before it spawns (an unknown policy) leaves no worker process behind."""
    import multiprocessing

    from bench.cli import main

    code = main(["run", "--policy", "no_such_module:Nothing", "--objects", "shapes", "--limit", "1", "--poses", "1",
                 "--workers", "2", "--out", str(tmp_path / "run")])
    assert code == 2 and "no_such_module" in capsys.readouterr().err
    assert not multiprocessing.active_children()
