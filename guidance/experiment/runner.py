"""Running a sweep: the missing (configuration, seed) runs on local processes or a Dask cluster.

``run_one(config_dict, seed)`` is the unit of work on either executor: it rebuilds the Config
from its dict, calls ``run_mission`` and returns the database row. It reads no global state,
so the same (configuration, seed) gives the same row, bit for bit, on a local process and on
a Dask worker (timings aside: ``store.TIMING``). Run ``i`` of every configuration uses seed
``i``: all configurations fly the same scenarios, so they compare run by run.

The driver (``run_sweep``) lives in one process and is the only writer of the database: it
keeps a bounded window of runs in flight, writes and commits each row as it arrives, and
orders the work seed-major (seed 0 of every configuration, then seed 1, ...) so that an
interrupted sweep has a balanced sample of every configuration. A failed run writes no row
(a rerun retries it); after ``MAX_FAILURES`` failures nothing new is started. Ctrl-C follows
``guidance.experiment.stop``: the first finishes the runs in flight and stops, the second
stops now (the local workers are killed; their runs write nothing); every finished row stays.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import signal
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

from guidance.config import config_from_dict
from guidance.experiment.progress import Progress
from guidance.experiment.stop import StopRequest
from guidance.experiment.store import Store
from guidance.experiment.sweep import ExperimentError, Sweep

MAX_FAILURES = 10
SCHEDULER_TIMEOUT_S = 10.0
POLL_S = 0.25                 # the driver's longest wait: how soon it sees a Ctrl-C


def run_one(config_dict: dict, seed: int) -> dict:
    """One run of one configuration: the row of ``runs`` (without its configuration hash)."""
    # here, not at the top: the driver process schedules runs without numba's and scipy's
    # start-up (the workers pay it once each); it breaks no cycle
    from guidance.mission import run_mission

    cfg = config_from_dict(config_dict)
    c0, t0 = time.process_time(), time.perf_counter()
    res = run_mission(cfg, seed)
    cpu_s, wall_s = time.process_time() - c0, time.perf_counter() - t0
    m = res.metrics()
    return {
        "seed": int(seed),
        "energy_wh": float(m["energy_wh"]),
        "error_m_mean": float(m["error_m_mean"]),
        "error_m_per_target": [float(x) for x in m["error_m_per_target"]],
        "observed_pct": [float(x) for x in m["observed_pct"]],
        "observed_pct_mean": float(sum(m["observed_pct"]) / len(m["observed_pct"])),
        "all_observed": int(bool(m["all_observed"])),
        "lost_at_end": int(bool(m["lost_at_end"])),
        "plans": int(m["plans"]),
        "plan_ms_mean": float(m["plan_ms_mean"]),
        "plan_ms_median": float(m["plan_ms_median"]),
        "plan_ms_max": float(m["plan_ms_max"]),
        "cpu_s": cpu_s,
        "wall_s": wall_s,
        "host": socket.gethostname(),
    }


# --------------------------------------------------------------------------- executors

def _orphan_watch(parent_pid: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent_pid:        # the driver died (kill -9): do not linger
            os._exit(1)


def _worker_init(parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # Ctrl-C is the driver's to handle
    threading.Thread(target=_orphan_watch, args=(parent_pid,), daemon=True).start()


class LocalExecutor:
    """``workers`` local processes (spawned: no state inherited from the driver)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool = cf.ProcessPoolExecutor(max_workers=workers,
                                           mp_context=mp.get_context("spawn"),
                                           initializer=_worker_init, initargs=(os.getpid(),))
        self.description = f"{workers} local process{'es' if workers > 1 else ''}"
        self.kind = "local"

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    def wait_any(self, futures, timeout_s: float):
        """(done, pending) once one is done, or after ``timeout_s`` (maybe none done)."""
        done, pending = cf.wait(futures, timeout=timeout_s, return_when=cf.FIRST_COMPLETED)
        return done, pending

    @staticmethod
    def outcome(fut):
        """(result, None) or (None, error text)."""
        if fut.cancelled():
            return None, "CancelledError"
        exc = fut.exception()
        if exc is None:
            return fut.result(), None
        return None, _error_text(exc)

    @staticmethod
    def cancel(fut) -> bool:
        return fut.cancel()                   # only runs not yet started

    def close(self, cancel: bool = False) -> None:
        """Wait for the workers to finish; ``cancel``: stop now, the workers killed mid-run
        (a pool only joins its workers, so a run left going would hold up the exit)."""
        if cancel:
            # no public handle on the workers before Python 3.14's terminate_workers()
            terminate = getattr(self.pool, "terminate_workers", None)
            if terminate is not None:
                terminate()
            else:
                for proc in list((self.pool._processes or {}).values()):
                    proc.terminate()
        self.pool.shutdown(wait=True, cancel_futures=cancel)


class DaskExecutor:
    """An existing ``dask.distributed`` cluster at ``address`` (``tcp://HOST:PORT``)."""

    def __init__(self, address: str, timeout_s: float | None = None):
        timeout_s = SCHEDULER_TIMEOUT_S if timeout_s is None else timeout_s
        try:
            import distributed
        except ImportError:
            raise ExperimentError("--scheduler needs dask.distributed: pip install "
                                  "'fovtrack[dask]'") from None
        self._distributed = distributed
        try:
            self.client = distributed.Client(address, timeout=f"{timeout_s}s",
                                             set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ExperimentError(f"--scheduler {address}: no answer ({msg})") from None
        nthreads = self.client.nthreads()
        self.workers = max(1, sum(nthreads.values()))
        self.description = (f"Dask cluster {address} ({len(nthreads)} workers, "
                            f"{self.workers} threads)")
        self.kind = "dask"
        self._completed = distributed.as_completed(loop=self.client.loop)

    def submit(self, fn, *args):
        fut = self.client.submit(fn, *args, pure=False)
        self._completed.add(fut)
        return fut

    def wait_any(self, futures, timeout_s: float):
        """(done, pending) once one is done, or after ``timeout_s`` (maybe none done)."""
        give_up = time.monotonic() + timeout_s
        while not self._completed.has_ready() and time.monotonic() < give_up:
            time.sleep(0.01)                   # as_completed has no wait with a timeout
        done = set(self._completed.next_batch(block=False))
        return done, set(futures) - done

    @staticmethod
    def outcome(fut):
        if fut.status == "finished":
            return fut.result(), None
        if fut.status == "cancelled":
            return None, "CancelledError"
        try:
            exc = fut.exception()
        except Exception as e:          # cancelled or lost futures raise here
            exc = e
        return None, _error_text(exc)

    @staticmethod
    def cancel(fut) -> bool:
        """Nothing: a client cannot tell queued from running, and the window is short."""
        return False

    def close(self, cancel: bool = False) -> None:
        """Closing the client releases its futures: the scheduler drops the runs left."""
        self.client.close()


def _error_text(exc: BaseException) -> str:
    last = traceback.format_exception_only(type(exc), exc)[-1].strip()
    return last.splitlines()[0] if last else type(exc).__name__


def make_executor(workers: int | None, scheduler: str | None):
    if scheduler:
        return DaskExecutor(scheduler)
    return LocalExecutor(workers or os.cpu_count() or 1)


# --------------------------------------------------------------------------- the driver

@dataclass
class SweepOutcome:
    runs_done: int = 0            # rows written by this invocation
    runs_todo: int = 0            # missing rows at the start
    runs_total: int = 0           # rows of this sweep in the database at the end
    runs_expected: int = 0        # configurations x runs
    wall_s: float = 0.0
    workers: int = 0
    executor: str = ""
    failures: list = field(default_factory=list)       # (label, seed, message)
    interrupted: bool = False
    fatal: str = ""               # the executor broke: the sweep stopped early

    @property
    def runs_per_s(self) -> float:
        return self.runs_done / self.wall_s if self.wall_s > 0 else 0.0


def missing_runs(sweep: Sweep, store: Store, runs: int) -> tuple[int, Iterator[tuple[int, int]]]:
    """How many (configuration index, seed) pairs have no row yet, and those pairs, seed-major
    (made as they are taken: a million runs of a sweep cost no list of a million)."""
    done = [store.done_seeds(c.hash) for c in sweep.configs]
    n_missing = sum(runs - sum(1 for s in d if s < runs) for d in done)
    pairs = ((ci, seed) for seed in range(runs) for ci in range(len(sweep.configs))
             if seed not in done[ci])
    return n_missing, pairs


def run_sweep(sweep: Sweep, store: Store, runs: int, executor, progress: Progress | None = None,
              run_fn: Callable = run_one) -> SweepOutcome:
    """Run every missing (configuration, seed < ``runs``) of ``sweep`` and store the rows;
    Ctrl-C (SIGINT) as ``guidance.experiment.stop`` says."""
    n_todo, todo = missing_runs(sweep, store, runs)
    out = SweepOutcome(runs_todo=n_todo, runs_expected=runs * len(sweep.configs),
                       workers=executor.workers, executor=executor.description)
    dicts = [c.cfg.to_dict() for c in sweep.configs]
    window = max(4, 2 * executor.workers)
    t0 = time.perf_counter()
    inflight: dict = {}
    stop = StopRequest()

    def note(text: str) -> None:
        if progress:
            progress.note(text)

    def collect(done) -> None:
        for fut in done:
            ci, seed = inflight.pop(fut)
            row, err = executor.outcome(fut)
            if err is not None:
                if err != "CancelledError":
                    out.failures.append((sweep.configs[ci].label, seed, err))
                    note(f"run failed: {sweep.configs[ci].label}, seed {seed}: {err}")
                continue
            row = dict(row, config_hash=sweep.configs[ci].hash, finished_unix=time.time())
            if store.insert_run(row):
                out.runs_done += 1
            if progress:
                progress.update(1)

    def step() -> bool:
        """Start what the window allows (nothing once stopping), collect what has finished;
        False when nothing is left in flight."""
        while not stop.finishing and len(inflight) < window \
                and len(out.failures) < MAX_FAILURES:
            item = next(todo, None)
            if item is None:
                break
            ci, seed = item
            inflight[executor.submit(run_fn, dicts[ci], seed)] = (ci, seed)
        if not inflight:
            return False
        done, _ = executor.wait_any(set(inflight), POLL_S)
        collect(done)
        return True

    told = 0
    with stop.on_sigint():
        try:
            while not stop.now:
                if stop.presses > told:          # the first Ctrl-C: drop what has not started
                    told = stop.presses
                    for fut in [f for f in inflight if executor.cancel(f)]:
                        del inflight[fut]
                    note(f"Ctrl-C: finishing the {len(inflight)} runs in flight, then stopping "
                         f"(Ctrl-C again to stop now); every finished run is kept")
                try:
                    if not step():
                        break
                except KeyboardInterrupt:       # raised by an executor, or off the main thread
                    stop.press()
        except BrokenProcessPool as exc:    # (cf.process is there only once a pool was made)
            # a worker died (killed, out of memory): what finished is stored; stop cleanly
            out.fatal = f"a worker process died ({_error_text(exc)})"
    out.interrupted = stop.finishing
    if stop.now:
        note(f"Ctrl-C again: stopping now; {len(inflight)} runs in flight dropped, every "
             f"finished run is kept")
    executor.close(cancel=stop.now or bool(out.fatal))
    out.wall_s = time.perf_counter() - t0
    out.runs_total = store.count([c.hash for c in sweep.configs], runs)
    return out
