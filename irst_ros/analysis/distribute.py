"""Independent tasks in this process or on a Dask cluster (``dask.distributed``).

``irst montecarlo`` and ``irst atlas`` take the same two options: ``--workers N`` starts a
local cluster of N single-threaded worker processes (numpy is faster one thread per
core), ``--scheduler tcp://HOST:PORT`` uses a running cluster, whose workers must have
irst_ros and its config importable. Without either, tasks run here in order.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Any, Callable, Iterator, Sequence

from irst_ros.errors import ConfigError, IrstError

CONNECT_TIMEOUT = '5s'
"""How long ``--scheduler`` tries to reach the scheduler before it gives up."""


def check_options(workers: int | None, scheduler: str | None) -> None:
    """Refuse ``--workers`` with ``--scheduler``, or fewer than one worker."""
    if workers is not None and scheduler is not None:
        raise ConfigError('give --workers (a local cluster) or --scheduler (an existing one), '
                          'not both')
    if workers is not None and workers < 1:
        raise ConfigError(f'--workers must be >= 1, got {workers}')


@contextmanager
def client_for(workers: int | None, scheduler: str | None) -> Iterator[Any]:
    """A Dask client on the chosen cluster, closed (with a local cluster) on leaving;
    None when neither option is given."""
    check_options(workers, scheduler)
    if workers is None and scheduler is None:
        yield None
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise IrstError('--workers and --scheduler need dask.distributed: pip install '
                        'distributed') from None
    cluster = None
    try:
        if scheduler is not None:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
    except (OSError, TimeoutError) as exc:
        raise IrstError(f'cannot reach the Dask scheduler {scheduler}: {exc}') from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_tasks(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]], *, client: Any,
              on_result: Callable[[int, Any], None]) -> None:
    """Call ``fn(*tasks[i])`` for every i, here or on ``client``'s cluster, and
    ``on_result(i, result)`` in this process as each finishes (in any order on a
    cluster). Each task gets a key of its own (``pure=False``), so two campaigns on one
    cluster never share results."""
    if client is None:
        for i, task in enumerate(tasks):
            on_result(i, fn(*task))
        return
    from distributed import as_completed
    futures = {client.submit(fn, *task, pure=False): i
               for i, task in enumerate(tasks)}
    for future in as_completed(futures):
        on_result(futures[future], future.result())
