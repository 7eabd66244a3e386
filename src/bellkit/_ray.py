"""Joining or starting a Ray cluster, one way for every Ray backend (sweeps, sharded planning)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from bellkit._extras import import_extra


@contextmanager
def ray_session(address: str | None, workers: int | None) -> Iterator[Any]:
    """The ``ray`` module with a cluster to use: the running one, else one started here and shut down after.

    A cluster started here joins ``address`` (``None``: a new local one with ``workers`` CPUs), with
    no dashboard and no worker logs on the driver.

    Raises:
        ImportError: Without Ray installed (naming the extra that brings it).
    """
    ray = import_extra("ray", "backend='ray'")
    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {"address": address, "include_dashboard": False, "log_to_driver": False}
        if address is None and workers is not None:
            kwargs["num_cpus"] = workers
        ray.init(**kwargs)
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()
