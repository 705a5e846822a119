"""Running a sweep on Ray: each missing trial a Ray task, each result cached as it finishes.

:func:`require_ray` imports Ray or raises :class:`RayMissingError` naming the
extra to install; nothing else in :mod:`piezotrack` imports Ray.
:func:`run_sweep` starts (or joins, with ``address``) a Ray instance, submits
the trials not cached under ``DIR`` (:mod:`piezotrack.sweep.store`), writes
each result to ``DIR/trials/<key>.json`` the moment it arrives, then the
results table and plots.

    Returns
    -------
    SweepResult A worker process that dies is retried by Ray
(``retries`` times); after that its trial is recorded as failed (and runs
again on the next start), the others finish.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from piezotrack.errors import PiezotrackError
from piezotrack.sweep.spec import SweepSpec, Trial

__all__ = ["INSTALL_HINT", "RayMissingError", "SweepResult", "ensure_ray", "require_ray", "run_sweep"]

log = logging.getLogger(__name__)

INSTALL_HINT = "pip install 'piezotrack[ray]'"

#: Environment of the workers of a local instance: one numba / BLAS thread each (Ray runs one trial per CPU).
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class RayMissingError(PiezotrackError, ImportError):
    """Ray (the optional extra) is not installed."""


def require_ray(what: str = "sweeps and tuning") -> Any:
    """The ``ray`` module, or :class:`RayMissingError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise RayMissingError(f"{what} run on Ray, which is not installed; install the extra: {INSTALL_HINT}") from None
    return ray


def ensure_ray(*, num_cpus: int | None = None, address: str | None = None) -> Any:
    """Ray, connected: the running instance if this process has one, else a new local one
    with ``num_cpus`` CPUs (default: all), or the cluster at ``address``."""
    ray = require_ray()
    if ray.is_initialized():
        return ray
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(
            num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": dict(WORKER_ENV)}
        )
    return ray


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """What a sweep run did: the trials it ran now, those it found cached, those that failed,
    and the table and figures it wrote."""

    ran: tuple[str, ...]
    cached: tuple[str, ...]
    failed: tuple[str, ...]
    results_csv: Path
    summary: Path
    figures: tuple[Path, ...]


def _task(params: dict, key: str) -> dict:
    from piezotrack.sweep.trial import run_trial

    return run_trial(params, key)


def _collect(
    ray: Any, pending: dict, out: Path, ran: list, failed: list, done: dict, on_result: Callable[[dict], None] | None
) -> None:
    """Store each result as its task finishes (in the order they finish)."""
    from piezotrack.sweep import store
    from piezotrack.sweep.trial import failed_result

    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        trial = pending.pop(ready[0])
        try:
            result = ray.get(ready[0])
        except Exception as exc:  # the worker died past its retries, or Ray failed the task
            result = failed_result(trial.params, trial.key, f"{type(exc).__name__}: {str(exc).splitlines()[0]}")
        store.write_trial(out, result)
        ran.append(trial.key)
        if result["status"] != "ok":
            failed.append(trial.key)
        done[trial.key] = result
        if on_result is not None:
            on_result(result)


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike,
    *,
    num_cpus: int | None = None,
    address: str | None = None,
    retries: int = 1,
    on_result: Callable[[dict], None] | None = None,
) -> SweepResult:
    """Run every trial of ``spec`` not yet cached under ``out``; write the table and plots.

    Parameters
    ----------
    spec : SweepSpec
    out : path-like
        The sweep folder (made if missing).
    num_cpus : int, optional
        CPUs of a new local Ray instance (default: all); one trial runs per CPU.
    address : str, optional
        An existing Ray cluster's address (``"auto"``, ``"ray://host:10001"``).
    retries : int
        Times Ray reruns a trial whose worker process died.
    on_result : callable, optional
        Called with each new result as it is stored (progress). If it raises (or the
        sweep is interrupted), the trials not yet stored are cancelled and the error propagates;
        the stored ones stay cached.

    Returns
    -------
    SweepResult
    """
    from piezotrack.sweep import store
    from piezotrack.sweep.plots import plot_erms

    out = Path(out)
    trials = spec.trials()
    done = store.load_done(out, trials)
    todo = [t for t in trials if t.key not in done]
    log.info("%d trials: %d cached, %d to run", len(trials), len(done), len(todo))
    ran, failed = [], []
    if todo:
        ray = ensure_ray(num_cpus=num_cpus, address=address)
        remote = ray.remote(num_cpus=1, max_retries=retries)(_task)
        pending: dict[Any, Trial] = {remote.remote(dict(t.params), t.key): t for t in todo}
        try:
            _collect(ray, pending, out, ran, failed, done, on_result)
        finally:  # interrupted (Ctrl-C, a callback raising): the trials not stored are dropped, not left running
            for ref in pending:
                ray.cancel(ref)
    results = [done[t.key] for t in trials]
    csv_path = store.write_results(out, results)
    summary = store.write_summary(out, results)
    figures = tuple(plot_erms(out, results))
    return SweepResult(
        tuple(ran), tuple(t.key for t in trials if t.key not in ran), tuple(failed), csv_path, summary, figures
    )
