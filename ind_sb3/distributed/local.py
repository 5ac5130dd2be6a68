"""Local worker processes: a spawn-context process pool, no server."""

from __future__ import annotations

import concurrent.futures
import multiprocessing
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

Job = TypeVar("Job")


def run_local(
    jobs: Sequence[Job],
    function: Callable[[Job], Any],
    workers: int,
    on_done: Callable[[Job, Any, BaseException | None], None],
) -> None:
    """Run ``function(job)`` for every job in ``workers`` processes; ``on_done(job, result, error)`` in this one.

    :param function: a picklable top-level function (the workers are spawned, not forked)
    :param on_done: called in the driver as each job ends, with its result or the exception it raised
    """
    context = multiprocessing.get_context("spawn")  # no forked torch / pygame state in the workers
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(function, job): job for job in jobs}
        try:
            for future in concurrent.futures.as_completed(futures):
                try:
                    result = future.result()
                except Exception as exc:
                    on_done(futures[future], None, exc)
                    continue
                on_done(futures[future], result, None)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
