"""The robustness benchmark (`drift bench`) from Python, in this process or on an executor.

A suite file (`suites/*.toml`) declares groups of cases, each run over noise seeds and scored
against limits. `run_suite` runs it and returns the scored `SuiteReport`; the table, failures and
output files are those of `drift bench`, bit for bit, wherever the runs ran:

    import drift_rc.bench as bench
    report = bench.run_suite("suites/ci.toml")                   # every core of this machine
    report = bench.run_suite("suites/ci.toml", executor="ray")   # on Ray: ray.init(...) first
    print(report.table()); report.write("runs/ci-bench")

Each run travels as its scenario's TOML text (`SuitePlan.run_texts`) and comes back as its
metrics' JSON text (`run_suite_case`): plain strings, so any executor with a `map` (a
`concurrent.futures` pool, a `multiprocessing.Pool`) serves as well as Ray. On a Ray cluster
(`ray.init(address="ray://head:10001")`), every worker needs `drift_rc` installed, for
example through `runtime_env={"pip": ["drift-rc"]}`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Protocol

from ._native import SuitePlan, SuiteReport, run_suite_case

__all__ = ["Mapper", "SuitePlan", "SuiteReport", "run_suite", "run_suite_case"]


class Mapper(Protocol):
    """Anything with `map(fn, *iterables)` in order: `concurrent.futures.Executor`,
    `multiprocessing.Pool` (its `starmap` is not needed)."""

    def map(self, fn: Callable[..., Any], /, *iterables: Iterable[Any]) -> Iterator[Any]: ...


def run_suite(
    suite: str | os.PathLike[str],
    *,
    groups: Sequence[str] | None = None,
    executor: str | Mapper | None = None,
    out: str | os.PathLike[str] | None = None,
) -> SuiteReport:
    """Runs the suite file `suite` (only `groups`, default all) and scores every run.

    `executor`: None runs in this process on every core (as `drift bench`); "ray" runs each run
    as a Ray task (on the cluster `ray.init` connected to, or a local one it starts); any
    `Mapper` runs them through its `map`. `out`: a folder to write `cases.csv`, `runs.csv`,
    `summary.json` and `overview.svg` into. Raises `ScenarioError` naming the file, line and key
    of a suite or scenario that does not load, `ParameterError` for a group the suite lacks.
    """
    if isinstance(executor, str) and executor != "ray":
        raise ValueError(f'executor = "{executor}": expected None, "ray" or an object with map')
    plan = SuitePlan(suite, list(groups) if groups is not None else None)
    if executor is None:
        report = plan.run()
    else:
        texts, labels = plan.run_texts(), plan.run_labels()
        if executor == "ray":
            metrics = _on_ray(texts, labels)
        else:
            metrics = list(executor.map(run_suite_case, texts, labels))
        report = plan.score(metrics)
    if out is not None:
        report.write(out)
    return report


def _on_ray(texts: list[str], labels: list[str]) -> list[str]:
    """Runs every run as a Ray task, one CPU each; the metrics in run order."""
    try:
        import ray
    except ImportError as e:
        raise ImportError('executor="ray" needs Ray: pip install "drift-rc[ray]"') from e
    if not ray.is_initialized():
        ray.init()
    task = ray.remote(num_cpus=1)(_run_case)
    return ray.get([task.remote(text, label) for text, label in zip(texts, labels, strict=True)])


def _run_case(text: str, label: str) -> str:
    """`run_suite_case` as a Python function, which Ray can ship by reference."""
    return run_suite_case(text, label)
