"""The Executor seam of the evaluation: in-process, a process pool, or a Dask cluster.

``open_executor(url, workers)`` is a context manager yielding a ``concurrent.futures.Executor``:
- nothing given: ``InlineExecutor`` (the calling process, the default);
- ``workers=N`` (N > 1): a ``ProcessPoolExecutor`` of N spawned processes;
- ``url="dask://HOST:PORT"`` (or ``tcp://HOST:PORT``): a ``distributed.Client`` to that scheduler
  and its ``get_executor(pure=False)``. A scheduler that does not answer within ``timeout_s`` is a
  one-line ``ValueError``.
Chunks are cut the same way whatever the executor, so all give bit-identical fitness values.
"""
from __future__ import annotations

import multiprocessing
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import contextmanager
from typing import Iterator
from urllib.parse import urlsplit

from controllers.evaluate import InlineExecutor

DASK_CONNECT_TIMEOUT_S = 5.0


def parse_dask_url(url: str) -> str:
    """``dask://HOST:PORT`` -> the scheduler address ``tcp://HOST:PORT``."""
    parts = urlsplit(url)
    if parts.scheme not in ("dask", "tcp") or not parts.hostname or parts.port is None:
        raise ValueError(f"executor: expected dask://HOST:PORT, got {url!r}")
    host = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
    return f"tcp://{host}:{parts.port}"


@contextmanager
def open_executor(url: str | None = None, workers: int | None = None,
                  timeout_s: float = DASK_CONNECT_TIMEOUT_S) -> Iterator[Executor]:
    if url is not None and workers not in (None, 1):
        raise ValueError("executor: give either --executor or --workers, not both")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers: must be a positive integer, got {workers!r}")
    if url is not None:
        address = parse_dask_url(url)
        try:
            from distributed import Client
        except ImportError:
            raise ValueError("executor: Dask is not installed (pip install 'dask[distributed]')") from None
        try:
            client = Client(address, timeout=f"{timeout_s}s", set_as_default=False)
        except (OSError, TimeoutError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"executor: no Dask scheduler answers at {url} ({first})") from None
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
    elif workers is not None and workers > 1:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
        try:
            yield pool
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    else:
        yield InlineExecutor()
