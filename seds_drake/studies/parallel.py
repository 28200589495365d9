"""Many independent runs, serially, with joblib or on a Dask cluster, resumable to a results file.

:func:`execute` runs a module-level function over a list of argument tuples
and yields each result as it finishes.  :func:`run_tasks` adds the
bookkeeping of a study: every :class:`Task` has a key; each result becomes
a record ``{"key": ..., **result}`` appended to a JSON-lines results file
(:class:`~seds_drake.studies.run_log.RunLog`) as soon as it finishes; a rerun
skips the keys already in the file; a progress bar counts the runs.

Where the runs go:

- ``scheduler=None, n_jobs=1``: in this process, one after the other;
- ``scheduler=None, n_jobs=N``: N joblib worker processes on this machine
  (``-1``: one per core);
- ``scheduler="tcp://host:8786"`` or a ``dask.distributed.Client``: the
  workers of a Dask cluster (which need ``seds_drake`` installed).

Tasks travel to worker processes by pickling, and Drake objects do not
pickle: a task carries plain data (arrays, numbers, configuration
dataclasses, model file bytes) and the function builds its Drake objects in
the worker.

Ctrl-C stops a study cleanly: :func:`run_tasks` raises :class:`Interrupted`
("interrupted; 6 of 40 runs kept in FILE"), whose records are all whole in
the results file, so a rerun goes on from there.  joblib workers ignore
Ctrl-C (their parent stops them) and end with their parent
(:mod:`seds_drake.core.processes`): on Linux the kernel kills a worker whose
parent died (``PR_SET_PDEATHSIG``), elsewhere a watchdog thread in the
worker sees its parent gone within half a second.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from seds_drake.core.processes import end_with_parent
from seds_drake.studies.run_log import KEY_FIELD, RunLog, key_text

#: What ``progress`` may be: off, a tqdm bar over the runs, or a callback ``(done, total)``.
Progress = bool | Callable[[int, int], None] | None


@dataclass(frozen=True)
class Task:
    """One run: the key that identifies it and the arguments of the run function.

    Attributes
    ----------
    key : dict
        JSON-able values that determine the run's result (and nothing else:
        a key that misses a setting returns stale results on resume, a key
        with a setting that does not matter only recomputes).
    args : tuple
        Positional arguments of the run function, after the shared ones.
    """

    key: dict
    args: tuple = ()


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_tasks`; the message says how many runs were kept, and where."""


#: joblib's warning when its generator is closed early (the runs it cancels or drops).
_CANCELLED = r".*(tasks which were still being processed|tasks have been successfully executed)"


def _check_n_jobs(n_jobs: int) -> int:
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs == 0:
        raise ValueError(f"n_jobs must be a non-zero integer (-1: all cores), got {n_jobs!r}")
    return n_jobs


def _indexed(
    fn: Callable, index: int, shared: tuple, args: tuple, parent: int | None = None
) -> tuple[int, Any]:
    if parent is not None:
        end_with_parent(parent)
    return index, fn(*shared, *args)


def execute(
    fn: Callable,
    tasks: Sequence[tuple],
    *,
    shared: tuple = (),
    n_jobs: int = 1,
    scheduler=None,
) -> Iterator[tuple[int, Any]]:
    """Yield ``(i, fn(*shared, *tasks[i]))`` for every task, in the order they finish.

    Parameters
    ----------
    fn : callable
        A module-level function (worker processes import it by name).
    tasks : sequence of tuple
        The arguments of each call, after ``shared``.
    shared : tuple
        Arguments common to every call (e.g. training arrays): sent to each
        Dask worker once rather than with every task.
    n_jobs : int
        joblib worker processes when no scheduler is given (1: this process).
    scheduler : None, str or dask.distributed.Client
        A Dask scheduler address or client; overrides ``n_jobs``.
    """
    n_jobs = _check_n_jobs(n_jobs)
    if scheduler is not None:
        yield from _execute_dask(fn, tasks, shared, scheduler)
    elif n_jobs == 1 or len(tasks) <= 1:
        for i, args in enumerate(tasks):
            yield i, fn(*shared, *args)
    else:
        from joblib import Parallel, delayed

        parallel = Parallel(n_jobs=n_jobs, return_as="generator_unordered")
        parent = os.getpid()
        results = parallel(
            delayed(_indexed)(fn, i, shared, args, parent) for i, args in enumerate(tasks)
        )
        try:
            for result in results:
                yield result
        finally:
            # Stopped early (Ctrl-C, an error): joblib cancels the rest and warns that it did.
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=_CANCELLED, category=UserWarning)
                results.close()


def _execute_dask(fn, tasks, shared, scheduler) -> Iterator[tuple[int, Any]]:
    from dask.distributed import Client, as_completed

    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        remote = client.scatter(list(shared), broadcast=True) if shared else []
        futures = {
            client.submit(fn, *remote, *args, pure=False): i for i, args in enumerate(tasks)
        }
        for future in as_completed(futures):
            yield futures[future], future.result()
    finally:
        if own:
            client.close()


def run_tasks(
    fn: Callable[..., dict],
    tasks: Sequence[Task],
    *,
    out: str | os.PathLike | None = None,
    shared: tuple = (),
    n_jobs: int = 1,
    scheduler=None,
    progress: Progress = None,
    desc: str = "runs",
    store: Callable[[dict], dict] | None = None,
    on_record: Callable[[dict], None] | None = None,
) -> list[dict]:
    """Run ``fn(*shared, *task.args)`` for every task whose key is not in ``out`` yet.

    Parameters
    ----------
    fn : callable returning dict
        The run; a module-level function whose result is JSON-able (NumPy
        values are converted) and has no ``"key"`` field.
    tasks : sequence of Task
        The runs, with distinct keys.
    out : path or None
        Results file (JSON lines, see :mod:`seds_drake.studies.run_log`): each
        finished run is appended as it finishes, runs found in it are not
        run again.  None keeps the records in memory only.
    shared, n_jobs, scheduler
        As in :func:`execute`.
    progress : bool or callable(done, total)
        True shows a tqdm bar over the runs (those read back count as done).
    desc : str
        Label of the progress bar.
    store : callable(dict) -> dict, optional
        Turns a finished run's result into the fields of its record, in this
        process (e.g. saves large arrays to a file and keeps its path).
    on_record : callable(dict), optional
        Called with each new record once it is written (e.g. to print it).

    Returns
    -------
    list of dict, one record per task in task order: ``{"key": task.key, **result}``
    as read back from JSON, whether it was computed now or read from ``out``.

    Raises
    ------
    ValueError
        For two tasks with the same key, or a bad ``n_jobs``.
    Interrupted
        On Ctrl-C, saying how many of the runs ``out`` keeps (those finished
        before it, read back or new); the workers are stopped.
    ~seds_drake.studies.run_log.RunLogLocked
        When another process is writing to ``out``.
    """
    _check_n_jobs(n_jobs)
    keys = [key_text(t.key) for t in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError("tasks must have distinct keys")
    with RunLog(out) as log:
        todo = [i for i, t in enumerate(tasks) if not log.has(t.key)]
        report = _Progress(progress, len(tasks), len(tasks) - len(todo), desc)
        runs = execute(fn, [tasks[i].args for i in todo], shared=shared, n_jobs=n_jobs,
                       scheduler=scheduler)
        try:
            for j, result in runs:
                if store is not None:
                    result = store(result)
                if KEY_FIELD in result:
                    raise ValueError(f"a run's result must not have a {KEY_FIELD!r} field")
                record = log.append({KEY_FIELD: tasks[todo[j]].key, **result})
                if on_record is not None:
                    on_record(record)
                report()
        except KeyboardInterrupt:
            kept = sum(log.has(t.key) for t in tasks)
            where = f"kept in {out}" if out is not None else "done (kept in memory only)"
            raise Interrupted(f"interrupted; {kept} of {len(tasks)} runs {where}") from None
        finally:
            runs.close()  # stops the workers now, not when the generator is collected
            report.close()
        return [log.get(t.key) for t in tasks]


class _Progress:
    """A step counter behind a tqdm bar, a callback or nothing."""

    def __init__(self, progress: Progress, total: int, done: int, desc: str) -> None:
        self.done, self.total = done, total
        self.callback = progress if callable(progress) else None
        self.bar = None
        if progress is True:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, desc=desc, unit="run")
        if self.callback is not None and done:
            self.callback(done, total)

    def __call__(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
        if self.callback is not None:
            self.callback(self.done, self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
