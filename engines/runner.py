"""One case runner for every tool: many (model, scenario, engine) runs on a swappable executor.

``validation/compare.py`` (one scenario set or the paper suite), ``validation/sweep.py``
(a parameter grid) and ``validation/bench.py`` (whole-scenario timings) all run
their cases through :func:`run_cases`:

* a :class:`Case` names a model and a scenario (files, names of shipped files,
  or objects already parsed) and an engine;
* cases of engine ``hmm`` that share a model, a time step and an output step
  are sent to the in-house engine together, as batches
  (:func:`hmm_core.compiled.batch.simulate_batch`: the batch kernel, cases in vector lanes); every
  other case runs alone (``engines.run``);
* the work goes to an executor: :class:`Serial` (this process),
  :class:`Processes` (a pool of worker processes that ignore Ctrl-C and end
  within a few seconds of an interrupt) or :class:`Dask` (a
  ``distributed.Client``, local or remote);
* each finished case is an :class:`Outcome`: ``ok``, ``stopped`` (a runaway
  or non-finite state: the rows so far and where and why), or ``error`` (an
  input error, e.g. an engine that cannot build the model, or an internal
  error with its traceback). A case's problem never stops the others.

A ``reduce`` function, run where the case ran, can turn each outcome into
something smaller before it travels back (a sweep keeps statistics, not rows).
"""
from __future__ import annotations

import math
import os
import signal
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from hmm_core.problem.errors import InputError, NotApplicable, SimulationError

#: cases per batch at most (more cases of one group are split into several batches)
MAX_BATCH = 256


@dataclass
class Case:
    """One run.

    model    : a ``hmm_core.problem.model.Model``, a model file or the name of a shipped model
    scenario : a ``hmm_core.problem.scenario.Scenario``, a scenario file, the name of a shipped
               scenario, or scenario data (a dict as ``tomllib`` gives it; ``source``
               names it in messages)
    engine   : a registry name (``engines.ENGINES``)
    key      : the caller's id of the case, handed back in its :class:`Outcome`
    cost     : a guess of its cost (e.g. simulated seconds); bigger ones start first
    """

    model: object
    scenario: object
    engine: str
    key: object = None
    cost: float = 1.0
    source: str = "scenario built in code"


@dataclass
class Outcome:
    """What became of a case.

    status  : ``ok``, ``stopped``, ``error`` or ``n/a`` (the engine cannot carry an option of
              the model or scenario exactly and refused it: ``hmm_core.problem.errors.NotApplicable``)
    result  : the rows (``hmm_core.reference.integrate.Result``; for ``stopped`` the rows before the
              stop), or None; ``None`` as well when a ``reduce`` function consumed them
    stop    : for ``stopped``: ``{"t": s, "quantity": …, "message": …}``
    error   : for ``error`` and ``n/a``: one line; ``kind`` ``input``, ``internal`` or ``n/a``
    trace   : the traceback of an internal error
    wall    : seconds the case took (a batch's time shared among its cases)
    value   : what ``reduce`` returned (None without one)
    batched : True when it ran in a batch of the in-house engine
    """

    key: object
    engine: str
    status: str = "ok"
    result: object = None
    stop: dict | None = None
    error: str | None = None
    kind: str | None = None
    trace: str | None = None
    wall: float = 0.0
    value: object = None
    batched: bool = False

    def frame(self):
        """The rows as the result table (a pandas DataFrame), or None."""
        return None if self.result is None else self.result.to_frame()


def one_line(exc: BaseException) -> str:
    """``Type: message`` on one line."""
    text = " / ".join(s.strip() for s in str(exc).splitlines() if s.strip())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


# --------------------------------------------------------------------------- building

def _model(m):
    from hmm_core.problem.model import Model, load_model
    from hmm_core.problem.shipped import resolve_model

    return m if isinstance(m, Model) else load_model(resolve_model(m))


def _scenario(s, model, source):
    from hmm_core.problem.scenario import Scenario, load_scenario, load_scenario_data
    from hmm_core.problem.shipped import resolve_scenario

    if isinstance(s, Scenario):
        return s
    if isinstance(s, dict):
        return load_scenario_data(s, model, source)
    return load_scenario(resolve_scenario(s), model)


class EngineBuildError(InputError):
    """An engine that cannot represent the model (e.g. the MJCF generator refuses it)."""

    def __init__(self, engine: str, source, exc: Exception):
        text = " / ".join(s.strip() for s in str(exc).splitlines() if s.strip())
        super().__init__(source, f"engine {engine}", f"a model the {engine} engine can build",
                         message=f"the {engine} engine cannot build this model: {text}")


def build_engine(name: str, system):
    """``engines.get_engine``; a ValueError of the engine's model builder is an input error."""
    import engines

    try:
        return engines.get_engine(name, system)
    except InputError:
        raise
    except ValueError as exc:
        raise EngineBuildError(name, system.model.source, exc) from None


def system_of(case: Case, models: dict | None = None):
    """The ``hmm_core.System`` of a case (``models`` caches models parsed from files)."""
    from hmm_core import System

    m = case.model
    if models is not None and isinstance(m, (str, Path)):
        if str(m) not in models:
            models[str(m)] = _model(m)
        model = models[str(m)]
    else:
        model = _model(m)
    return System(model, _scenario(case.scenario, model, case.source))


# --------------------------------------------------------------------------- running

def _outcome_of_error(case: Case, exc: BaseException, t0: float) -> Outcome:
    if isinstance(exc, NotApplicable):
        return Outcome(case.key, case.engine, "n/a", error=str(exc), kind="n/a",
                       wall=time.perf_counter() - t0)
    if isinstance(exc, InputError):
        return Outcome(case.key, case.engine, "error", error=str(exc), kind="input",
                       wall=time.perf_counter() - t0)
    return Outcome(case.key, case.engine, "error", error="internal error: " + one_line(exc),
                   kind="internal", trace=traceback.format_exc(), wall=time.perf_counter() - t0)


def run_one(case: Case, progress=None, models=None) -> Outcome:
    """Run one case in this process (``progress``: ``fraction -> None`` of its rows)."""
    import engines

    t0 = time.perf_counter()
    try:
        system = system_of(case, models)
        eng = build_engine(case.engine, system)
        try:
            res = engines.run(system, eng, progress=progress)
            out = Outcome(case.key, case.engine, "ok", result=res)
        except SimulationError as exc:
            out = Outcome(case.key, case.engine, "stopped", result=exc.partial,
                          stop={"t": float(exc.time), "quantity": exc.quantity,
                                "message": str(exc)})
    except Exception as exc:  # noqa: BLE001 - a case's problem is its outcome
        return _outcome_of_error(case, exc, t0)
    out.wall = time.perf_counter() - t0
    return out


def run_batch(cases: list[Case], models=None, threads: bool = True) -> list[Outcome]:
    """Cases of engine ``hmm`` with one model, dt and output step, in one compiled batch.

    A case whose system cannot be built gets its own error outcome; the rest run
    together. Each outcome is what :func:`run_one` would give (the rows equal a
    single run's to round-off, tests/test_runner.py)."""
    from hmm_core.compiled.batch import simulate_batch

    t0 = time.perf_counter()
    outs: list[Outcome | None] = [None] * len(cases)
    systems, where = [], []
    for i, c in enumerate(cases):
        try:
            systems.append(system_of(c, models))
            where.append(i)
        except Exception as exc:  # noqa: BLE001
            outs[i] = _outcome_of_error(c, exc, t0)
    if systems:
        try:
            results = simulate_batch(systems, threads=threads)
        except Exception:  # noqa: BLE001 - then every case alone, to say which failed
            for i in where:
                outs[i] = run_one(cases[i], models=models)
            return outs
        share = (time.perf_counter() - t0) / len(systems)
        for i, r in zip(where, results):
            c = cases[i]
            if isinstance(r, SimulationError):
                outs[i] = Outcome(c.key, c.engine, "stopped", result=r.partial,
                                  stop={"t": float(r.time), "quantity": r.quantity,
                                        "message": str(r)}, wall=share, batched=True)
            else:
                outs[i] = Outcome(c.key, c.engine, "ok", result=r, wall=share, batched=True)
    return outs


@dataclass
class Task:
    """A unit of work for an executor: one case, or a batch of hmm cases."""

    cases: list
    batch: bool = False
    reduce: object = None
    single_thread: bool = False

    @property
    def cost(self) -> float:
        return sum(c.cost for c in self.cases)


def _raw(task: Task) -> list[Outcome]:
    models: dict = {}
    if task.batch:
        return run_batch(task.cases, models, threads=not task.single_thread)
    return [run_one(c, models=models) for c in task.cases]


def _reduced(task: Task, outs):
    """Each outcome with ``task.reduce`` applied (lazily: one at a time)."""
    for o in outs:
        if task.reduce is not None:
            try:
                o.value = task.reduce(o)
            except Exception as exc:  # noqa: BLE001 - the reduction of one case failed
                o.status, o.error, o.kind = "error", "internal error: " + one_line(exc), "internal"
                o.trace = traceback.format_exc()
            o.result = None
        yield o


def run_task(task: Task) -> list[Outcome]:
    """Run a task where the executor put it (top-level, so that it pickles)."""
    return list(_reduced(task, _raw(task)))


def _same_step(case: Case):
    """``(dt, output_dt)`` of a case's scenario (read cheaply; a file that cannot be read is
    a group of its own, its error comes when it runs)."""
    from hmm_core.problem.scenario import Scenario

    s = case.scenario
    if isinstance(s, Scenario):
        return (s.dt, s.output_dt)
    data = s
    if not isinstance(s, dict):
        try:
            from hmm_core.problem.shipped import resolve_scenario
            from hmm_core.problem.tomlio import read_toml

            data = read_toml(resolve_scenario(s))
        except Exception:  # noqa: BLE001
            return ("unreadable", str(s))
    return (data.get("dt", 0.005), data.get("output_dt", 0.05))


def plan(cases: list[Case], batch: bool = True, workers: int = 1, reduce=None) -> list[Task]:
    """The tasks of ``cases``: ``hmm`` cases grouped into batches (one model, dt and output
    step; at most :data:`MAX_BATCH` cases, and one batch per worker of a group big enough
    that every worker gets two cases or more), every other case alone."""
    tasks: list[Task] = []
    groups: dict = {}
    order = {id(c): i for i, c in enumerate(cases)}
    for c in cases:
        if batch and c.engine == "hmm":
            mkey = id(c.model) if not isinstance(c.model, (str, Path)) else str(c.model)
            groups.setdefault((mkey, _same_step(c)), []).append(c)
        else:
            tasks.append(Task([c], reduce=reduce, single_thread=workers > 1))
    for group in groups.values():
        if len(group) == 1:
            tasks.append(Task(group, reduce=reduce, single_thread=workers > 1))
            continue
        parts = max(1, math.ceil(len(group) / MAX_BATCH), min(workers, len(group) // 2))
        group = sorted(group, key=lambda c: -c.cost)
        for p in range(parts):              # round-robin: parts of equal cost
            chunk = group[p::parts]
            if chunk:
                tasks.append(Task(chunk, batch=len(chunk) > 1, reduce=reduce,
                                  single_thread=workers > 1))
    # in the order of the cases given (a task where its first case stands): a serial run
    # does them in that order; pools start the costliest first
    tasks.sort(key=lambda t: min(order[id(c)] for c in t.cases))
    return tasks


# --------------------------------------------------------------------------- executors

class Serial:
    """Every task in this process, in order (the in-house batches use numba's threads).

    ``progress(case, fraction)``, if given, follows the rows of each case that runs alone.
    """

    workers = 1

    def __init__(self, progress=None):
        self.progress = progress

    def run(self, tasks):
        for t in tasks:
            if self.progress is not None and not t.batch:
                c = t.cases[0]
                outs = [run_one(c, progress=lambda f, c=c: self.progress(c, f))]
            else:
                outs = _raw(t)
            # reduced one by one, so that an interrupt keeps the outcomes handed over so far
            yield t, _reduced(t, outs)


def _worker_init():
    """Pool workers: Ctrl-C goes to the whole process group, only the main process acts on
    it (it ends the workers); SIGTERM ends a worker at once."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def stop_workers(pool) -> None:
    """End a pool's worker processes now (they compute; nothing of theirs is half-written)."""
    import multiprocessing

    procs = list(multiprocessing.active_children())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    deadline = time.monotonic() + 3.0
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)


def mp_context():
    """The multiprocessing context for worker processes: ``fork`` (fast; the parent's compiled
    kernels are inherited) unless this process has started numba's thread pool, whose GNU
    OpenMP aborts a forked child; then ``forkserver``."""
    import multiprocessing

    return multiprocessing.get_context("forkserver" if _thread_pool_started() else "fork")


def _thread_pool_started() -> bool:
    """Has this process launched numba's parallel thread pool (an OpenMP one is not fork-safe)?"""
    try:
        from numba.np.ufunc import parallel

        return bool(parallel._is_initialized)
    except Exception:  # noqa: BLE001 - not knowing: assume it has
        return True


class Processes:
    """A pool of ``jobs`` worker processes; the costliest tasks start first. On any
    exception in the caller (Ctrl-C included) the workers are ended within seconds."""

    def __init__(self, jobs: int):
        self.workers = max(1, int(jobs))

    def run(self, tasks):
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # the workers' own batches run on one thread each (see mp_context)
        pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_init,
                                   mp_context=mp_context())
        try:
            futs = {pool.submit(run_task, t): t for t in sorted(tasks, key=lambda t: -t.cost)}
            for fut in as_completed(futs):
                yield futs[fut], fut.result()
        except BaseException:
            stop_workers(pool)
            raise
        pool.shutdown(wait=True)


class Dask:
    """Tasks on a ``distributed.Client`` (a local or a remote cluster); unfinished tasks are
    cancelled when the caller stops. A task lost with its worker becomes error outcomes."""

    def __init__(self, client):
        self.client = client
        self.workers = max(1, len(client.scheduler_info().get("workers", {})))

    def run(self, tasks):
        import uuid

        from distributed import as_completed

        tag = uuid.uuid4().hex[:8]
        futures = {self.client.submit(run_task, t, pure=False, key=f"run-{i}-{tag}"): t
                   for i, t in enumerate(sorted(tasks, key=lambda t: -t.cost))}
        try:
            for fut in as_completed(list(futures)):
                task = futures.pop(fut)
                try:
                    yield task, fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker
                    yield task, [Outcome(c.key, c.engine, "error", kind="internal",
                                         error="internal error: " + one_line(exc))
                                 for c in task.cases]
        finally:
            if futures:
                self.client.cancel(list(futures))


def executor_for(jobs: int | None = None, client=None):
    """:class:`Dask` on ``client``, :class:`Processes` for ``jobs > 1``, else :class:`Serial`."""
    if client is not None:
        return Dask(client)
    if jobs is not None and jobs > 1:
        return Processes(jobs)
    return Serial()


def run_cases(cases, executor=None, *, batch: bool = True, reduce=None, on_outcome=None):
    """Run ``cases`` on ``executor`` (default :class:`Serial`); returns their outcomes in
    the order of ``cases``. ``on_outcome(case_index, outcome)`` is called in this process as
    each finishes. ``batch=False`` runs every case alone."""
    cases = list(cases)
    executor = executor or Serial()
    index = {id(c): i for i, c in enumerate(cases)}
    tasks = plan(cases, batch=batch, workers=executor.workers, reduce=reduce)
    out: list[Outcome | None] = [None] * len(cases)
    for task, outs in executor.run(tasks):
        for c, o in zip(task.cases, outs):
            i = index[id(c)]
            out[i] = o
            if on_outcome is not None:
                on_outcome(i, o)
    return out


def cores() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


__all__ = ["Case", "Outcome", "Serial", "Processes", "Dask", "executor_for", "run_cases",
           "run_one", "run_batch", "plan", "build_engine", "EngineBuildError", "system_of",
           "cores", "one_line", "stop_workers", "MAX_BATCH"]
