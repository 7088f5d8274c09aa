"""Where units run: this process, local worker processes, or Ray actors.

Every backend hands out Workers that take one unit at a time (`submit`) and report through
`Backend.wait` as an Outcome: "ok" (a result), "error" (the unit raised; the worker lives
on), "dead" (the worker is gone: crashed, killed, or could not be reached) or "fatal" (a
worker could not even set up the job). A worker confirms each unit it starts: a "dead"
outcome says whether the unit had been confirmed (`started`), so a death inside a unit is
that unit's, and only a worker that dies before it starts one is a start failure. The scheduler (bench.execution.executor) is the same
for all of them.
"""

from __future__ import annotations

import ctypes
import gc
import multiprocessing as mp
import os
import signal
import threading
import time
import traceback
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as wait_ready
from typing import Any

from bench.execution.job import Job, Task, UnitResult


@dataclass
class Outcome:
    kind: str  # "ok" | "error" | "dead" | "fatal"
    detail: str = ""
    result: UnitResult | None = None
    started: bool = True  # "dead": the worker had confirmed the unit it was given


def _short_error(exc: BaseException) -> str:
    frame = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
    where = f" ({os.path.basename(frame[0].filename)}:{frame[0].lineno})" if frame else ""
    return f"{type(exc).__name__}: {exc}{where}"


# How a worker asks the parent for something mid-unit (a plan from the policy the parent
# holds, see TrialJob.shared_planner): set by the backend before the job is set up.
_ASK_PARENT: Any = None


def ask_parent(payload: Any) -> Any:
    """Send `payload` to the parent's job.serve() and wait for its answer."""
    if _ASK_PARENT is None:
        raise RuntimeError("this backend cannot ask the parent (use --backend local)")
    return _ASK_PARENT(payload)


def _trim_heap() -> None:
    """Give the memory freed by the last object's models back to the OS (glibc's
    malloc_trim): without it, a worker's resident memory grew by half over 2,000 trials,
    from heap fragmentation. A worker process collects its garbage cycles first (WorkerCore)."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter (malloc.h)
LARGE_BLOCK = 1 << 20  # bytes: from this size up, an allocation is its own mapping


def return_large_blocks_when_freed() -> None:
    """A worker's allocations of 1 MiB and more (a cached model's bytes, a model, MjData) each get
    their own mapping, given back to the OS when freed. glibc's default raises that threshold
    after the first such block is freed (up to 32 MiB), so an object's multi-megabyte buffers
    stayed in the heap: a worker's memory stepped up 5-25 MB at each object's first trial
    (perf's memory growth measure read 21%). Measured here on the 40-trial UR5 run: resident
    memory 189-203 MB against 192-230 MB, the same trials."""
    try:
        ctypes.CDLL("libc.so.6").mallopt(M_MMAP_THRESHOLD, LARGE_BLOCK)
    except (OSError, AttributeError):
        pass  # not glibc: its own allocator's defaults


def release_memory(collect: bool) -> None:
    """Between two objects: the last one's memory back to the OS. `collect`: first collect the
    garbage cycles, where the last object's meshes sit (trimesh's caches point back at their
    mesh); left to the collector's own schedule they kept 30-90 MB of dead objects in a worker,
    most of its memory "growth" over a run."""
    if collect:
        gc.collect()
    _trim_heap()


class WorkerCore:
    """The worker's side: the job set up once, the current object's context kept across its units."""

    def __init__(self, job: Job, own_process: bool = False) -> None:
        self.job = job
        if own_process:  # not in the user's own process, whose allocator is theirs
            return_large_blocks_when_freed()
        job.setup()
        self._key: str | None = None
        self._ctx: Any = None
        # A worker process (not the user's own process, whose garbage this would keep forever):
        # what the set-up made (modules, the policy, torch) lives as long as the worker, so the
        # collector stops scanning it, and a full collection at each object costs ~0.4 ms, not ~100.
        self._collect = own_process
        if own_process:
            gc.freeze()

    def run(self, task: Task, unit: Hashable) -> Outcome:
        try:
            first = task.key != self._key
            if first:
                self._key, self._ctx = None, None
                release_memory(collect=self._collect)
                self._ctx = self.job.open(task)
                self._key = task.key
            result = self.job.run(self._ctx, task, unit)
            if first and self._collect:
                _trim_heap()  # the compiler's scratch (an object's first unit compiles its models): ~30 MB, cold
            return Outcome("ok", result=result)
        except Exception as exc:  # a bug or a user's code: the unit is retried, then recorded as crashed
            self._key, self._ctx = None, None
            return Outcome("error", _short_error(exc))


class Worker:
    unit_started: bool = True  # whether the worker confirmed the unit it was last given
    started_at: float | None = None  # time.monotonic() of that confirmation, where the backend sees it

    def submit(self, task: Task, unit: Hashable) -> None:
        raise NotImplementedError

    def kill(self) -> None:
        pass


# --- in this process --------------------------------------------------------------------
class _InProcessWorker(Worker):
    def __init__(self, wid: int, core: WorkerCore) -> None:
        self.wid, self.core = wid, core
        self.outcome: Outcome | None = None

    def submit(self, task: Task, unit: Hashable) -> None:
        self.outcome = self.core.run(task, unit)


class InProcessBackend:
    """Units run in the caller's process, one at a time: no isolation, for tests and debugging."""

    def __init__(self, job: Job, cfg: Any) -> None:
        self.job = job
        self._core: WorkerCore | None = None

    def spawn(self, wid: int) -> Worker:
        if self._core is None:
            global _ASK_PARENT
            _ASK_PARENT = lambda payload: self.job.serve([payload])[0]  # noqa: E731 - the parent is here
            self._core = WorkerCore(self.job)
        return _InProcessWorker(wid, self._core)

    def wait(self, busy: list[Worker], timeout: float) -> list[tuple[int, Outcome]]:
        out = []
        for w in busy:
            assert isinstance(w, _InProcessWorker) and w.outcome is not None
            out.append((w.wid, w.outcome))
            w.outcome = None
        return out

    def shutdown(self) -> None:
        global _ASK_PARENT
        self._core, _ASK_PARENT = None, None


# --- local worker processes -------------------------------------------------------------
def _die_with_parent() -> None:
    """Linux: the kernel kills this worker when the parent dies (kill -9 included)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # elsewhere a worker notices on its next receive


def _process_main(conn: Connection, job: Job | None, warm_up: Callable[[], None] | None = None) -> None:
    """A worker's life. `job` None (a prestarted worker): run `warm_up` (imports) while the
    parent is still setting up, then take the job as the first message."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    _die_with_parent()
    global _ASK_PARENT
    if job is None:
        if warm_up is not None:
            try:
                warm_up()
            except Exception:  # noqa: S110 - only a head start: the job's own set-up reports any error
                pass
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return  # never used: the parent discarded it or is gone
        except Exception as exc:  # the job does not unpickle here (a module the parent had, this one not)
            conn.send(Outcome("fatal", _short_error(exc)))
            return
        if job is None:
            return

    def ask(payload: Any) -> Any:
        conn.send(("ask", payload))
        msg = conn.recv()
        if msg is None:  # the parent is shutting down
            raise SystemExit(0)
        return msg[1]

    _ASK_PARENT = ask
    try:
        core = WorkerCore(job, own_process=True)
    except Exception as exc:
        conn.send(Outcome("fatal", _short_error(exc)))
        return
    conn.send(Outcome("ok"))  # ready
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        try:
            conn.send(("started",))  # the unit is this worker's from here on: a death now is the unit's
            conn.send(core.run(*msg))
        except (BrokenPipeError, OSError):
            return


def _start_process(ctx: mp.context.BaseContext, args: tuple, name: str) -> tuple[Connection, mp.process.BaseProcess]:
    """A worker process running _process_main(child_end, *args), and the parent's end of its pipe."""
    conn, child = ctx.Pipe(duplex=True)
    proc = ctx.Process(target=_process_main, args=(child, *args), daemon=True, name=name)
    # The child is born ignoring Ctrl-C (an ignored signal stays ignored through exec, and
    # Python then installs no KeyboardInterrupt handler): one still importing the job's
    # modules when Ctrl-C comes would otherwise print a traceback. The parent ignores it
    # only for the start itself.
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
    try:
        proc.start()
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    child.close()
    return conn, proc


# Worker processes started before their job exists (prestart), taken by LocalBackend.spawn.
_PRESTARTED: list[tuple[Connection, mp.process.BaseProcess]] = []


def prestart_workers(count: int, warm_up: Callable[[], None] | None = None) -> None:
    """Start `count` local worker processes now, each running `warm_up` (a picklable function
    that imports what the job will need), before the caller has
    built its job: a spawned worker spends about a second on its imports, and the parent
    spends as long on its own before it can spawn one, so started first they overlap (a
    40-trial run here: the worker's first unit about a second sooner). Those the run never
    takes are ended by discard_prestarted()."""
    ctx = mp.get_context("spawn")
    for i in range(count):
        _PRESTARTED.append(_start_process(ctx, (None, warm_up), f"bench-worker-prestarted-{i}"))


def discard_prestarted() -> None:
    """End the prestarted workers that no run took."""
    while _PRESTARTED:
        conn, proc = _PRESTARTED.pop()
        proc.kill()  # it holds nothing but imports
        proc.join(5)
        conn.close()


def _take_prestarted() -> tuple[Connection, mp.process.BaseProcess] | None:
    while _PRESTARTED:
        conn, proc = _PRESTARTED.pop(0)
        if proc.is_alive():
            return conn, proc
        conn.close()
    return None


class _ProcessWorker(Worker):
    def __init__(self, wid: int, job: Job, ctx: mp.context.BaseContext,
                 prestarted: tuple[Connection, mp.process.BaseProcess] | None = None) -> None:
        self.wid = wid
        if prestarted is None:
            self.conn, self.proc = _start_process(ctx, (job,), f"bench-worker-{wid}")
        else:  # already running its imports (prestart): it takes the job as its first message
            self.conn, self.proc = prestarted
            try:
                self.conn.send(job)
            except (BrokenPipeError, OSError):
                pass  # it died meanwhile: wait() reports it as a start failure
        self.ready = False
        self.unit_started = False

    def submit(self, task: Task, unit: Hashable) -> None:
        self.unit_started, self.started_at = False, None
        try:
            self.conn.send((task, unit))
        except (BrokenPipeError, OSError):
            pass  # it died: wait() reports it

    def kill(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(5)

    def death(self) -> str:
        self.proc.join(5)
        code = self.proc.exitcode
        if code is not None and code < 0:
            try:
                return f"worker killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"worker killed by signal {-code}"
        return f"worker exited with code {code}"


class LocalBackend:
    """One process per worker (spawned: a forked child must not inherit the parent's GL
    context), each with its own policy, models and GL context."""

    def __init__(self, job: Job, cfg: Any) -> None:
        self.job = job
        self._ctx = mp.get_context("spawn")
        self._workers: dict[int, _ProcessWorker] = {}

    def spawn(self, wid: int) -> Worker:
        old = self._workers.get(wid)
        if old is not None:
            old.kill()
            old.conn.close()
        w = _ProcessWorker(wid, self.job, self._ctx, _take_prestarted())
        self._workers[wid] = w
        return w

    def wait(self, busy: list[Worker], timeout: float) -> list[tuple[int, Outcome]]:
        procs = [w for w in busy if isinstance(w, _ProcessWorker)]
        handles = {}
        for w in procs:
            handles[w.conn] = w
            handles[w.proc.sentinel] = w
        out: dict[int, Outcome] = {}
        asks: list[tuple[_ProcessWorker, Any]] = []
        for ready in wait_ready(list(handles), timeout):
            w = handles[ready]
            if w.wid in out:
                continue
            outcome = self._receive(w, asks)
            if outcome is not None:
                out[w.wid] = outcome
        if asks:  # every request that came in at once, served together (a batch for a network)
            answers = self.job.serve([payload for _, payload in asks])
            for (w, _), answer in zip(asks, answers):
                try:
                    w.conn.send(("answer", answer))
                except (BrokenPipeError, OSError):
                    pass  # it died meanwhile: its sentinel says so
        return list(out.items())

    def _receive(self, w: _ProcessWorker, asks: list) -> Outcome | None:
        while True:
            try:
                if not w.conn.poll():
                    if w.proc.is_alive():
                        return None
                    return Outcome("dead", w.death(), started=w.unit_started)
                msg = w.conn.recv()
            except (EOFError, OSError):
                return Outcome("dead", w.death(), started=w.unit_started)
            if isinstance(msg, tuple) and msg[0] == "started":
                w.unit_started, w.started_at = True, time.monotonic()
                continue
            if isinstance(msg, tuple) and msg[0] == "ask":
                asks.append((w, msg[1]))
                return None  # it waits for the answer: nothing more will come from it now
            if not w.ready:  # the ready message (or a failed setup) comes first
                w.ready = True
                if msg.kind == "fatal":
                    return msg
                continue
            return msg

    def shutdown(self) -> None:
        for w in self._workers.values():
            try:
                w.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for w in self._workers.values():
            w.proc.join(2)
            w.kill()
            w.conn.close()
        self._workers.clear()


# --- Ray ----------------------------------------------------------------------------------
class _RayWorker(Worker):
    def __init__(self, wid: int, actor: Any) -> None:
        self.wid, self.actor = wid, actor
        self.ref: Any = None
        # An actor runs its calls in order: once ready() has answered, it was set up and went on
        # to the unit, which is then the one a death belongs to (the confirmation).
        self.ready_ref = actor.ready.remote()

    @property
    def unit_started(self) -> bool:  # type: ignore[override]
        import ray

        done, _ = ray.wait([self.ready_ref], timeout=0)
        if not done:
            return False
        try:
            ray.get(done[0])
        except ray.exceptions.RayError:
            return False
        return True

    def submit(self, task: Task, unit: Hashable) -> None:
        self.ref = self.actor.run.remote(task, unit)

    def kill(self) -> None:
        import ray

        ray.kill(self.actor, no_restart=True)


class RayBackend:
    """Each worker is a Ray actor (its own process, policy, models and GL context), on this
    machine by default or on the cluster at `cfg.address`."""

    def __init__(self, job: Job, cfg: Any) -> None:
        try:
            import ray
        except ImportError:
            from bench.errors import BenchError
            raise BenchError("--backend ray needs Ray: pip install 'graspbench[ray]'") from None
        self.ray = ray
        self.job = job
        if not ray.is_initialized():
            env = {k: os.environ[k] for k in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "GRASPBENCH_CACHE") if k in os.environ}
            kwargs: dict[str, Any] = {"runtime_env": {"env_vars": env}, "log_to_driver": False,
                                      "include_dashboard": False, "configure_logging": False}
            if cfg.address:
                kwargs["address"] = cfg.address
            else:
                kwargs["num_cpus"] = max(1, cfg.workers)
            ray.init(**kwargs)
            self._started = True
        else:
            self._started = False
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0)(_RayActor)
        self._workers: dict[int, _RayWorker] = {}

    def spawn(self, wid: int) -> Worker:
        w = _RayWorker(wid, self._actor_class.remote(self.job))
        self._workers[wid] = w
        return w

    def wait(self, busy: list[Worker], timeout: float) -> list[tuple[int, Outcome]]:
        ray = self.ray
        by_ref = {w.ref: w for w in busy if isinstance(w, _RayWorker)}
        ready, _ = ray.wait(list(by_ref), num_returns=1, timeout=timeout)
        out = []
        for ref in ready:
            w = by_ref[ref]
            try:
                out.append((w.wid, ray.get(ref)))
            except ray.exceptions.RayActorError as exc:
                out.append((w.wid, Outcome("dead", f"Ray actor died: {str(exc).splitlines()[0][:200]}",
                                           started=w.unit_started)))
            except ray.exceptions.RayError as exc:
                out.append((w.wid, Outcome("dead", f"Ray: {type(exc).__name__}", started=w.unit_started)))
        return out

    def shutdown(self) -> None:
        for w in self._workers.values():
            try:
                self.ray.kill(w.actor, no_restart=True)
            except Exception:  # already gone
                pass
        self._workers.clear()
        if self._started:
            self.ray.shutdown()


class _RayActor:
    def __init__(self, job: Job) -> None:
        self.core = WorkerCore(job, own_process=True)

    def ready(self) -> bool:
        return True

    def run(self, task: Task, unit: Hashable) -> Outcome:
        return self.core.run(task, unit)


BACKENDS: dict[str, type] = {"inprocess": InProcessBackend, "local": LocalBackend, "ray": RayBackend}
