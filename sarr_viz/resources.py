"""How many CPU threads and processes a job should use: the cores it may run on, less the load.

One rule for the trainer's torch threads and data-loader workers and for the renderer's
worker processes (``render-dataset --workers``).  Oversubscribing a shared machine is
expensive: OpenMP's spinning threads collapse when other processes hold the cores (a
2-core machine trained at 1 sample/s with torch's default 2 threads against 7 with one),
so the default is what is free, not what exists.

* cores: the CPUs this process may run on (``os.sched_getaffinity``; ``os.cpu_count``
  where that is missing), capped by a cgroup CPU quota (``/sys/fs/cgroup/cpu.max``).
* load: the 1-minute load average (``os.getloadavg``): runnable processes of other jobs.
* free cores: ``round(cores - load)``, clamped to ``[1, cores]``.
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass
from pathlib import Path

__all__ = ["CpuBudget", "available_cores", "machine_load", "cpu_budget"]

_CPU_MAX = Path("/sys/fs/cgroup/cpu.max")


def available_cores() -> int:
    """CPUs this process may run on (affinity mask, capped by a cgroup v2 quota), >= 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        cores = os.cpu_count() or 1
    try:
        quota, period = _CPU_MAX.read_text().split()[:2]
        if quota != "max" and float(period) > 0:
            cores = min(cores, max(1, math.ceil(float(quota) / float(period))))
    except (OSError, ValueError):  # no cgroup v2 quota
        pass
    return max(1, cores)


def machine_load() -> float:
    """The 1-minute load average (0 where the platform has none)."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return 0.0


@dataclass(frozen=True)
class CpuBudget:
    """What a job may use, and why (for the log line).

    Attributes:
        cores: CPUs this process may run on.
        load: the load average seen.
        free: cores not busy with other work: ``round(cores - load)`` in ``[1, cores]``.
        processes: how many processes of this job share them (e.g. torchrun's local ranks).
    """

    cores: int
    load: float
    free: int
    processes: int = 1

    @property
    def per_process(self) -> int:
        """Free cores for each of the job's processes, >= 1."""
        return max(1, self.free // max(1, self.processes))

    def describe(self) -> str:
        share = f", shared by {self.processes} processes" if self.processes > 1 else ""
        return f"{self.cores} cores available, load {self.load:.1f}, {self.free} free{share}"


def cpu_budget(processes: int = 1, cores: int | None = None, load: float | None = None) -> CpuBudget:
    """The free cores of this machine for a job of ``processes`` processes.

    Args:
        processes: processes of the job on this machine (each gets ``free // processes``).
        cores, load: override what is measured (tests, or a user who knows better).

    Returns:
        :class:`CpuBudget`.
    """
    c = available_cores() if cores is None else max(1, int(cores))
    ld = machine_load() if load is None else float(load)
    if not math.isfinite(ld) or ld < 0:
        ld = 0.0
    free = int(min(c, max(1, round(c - ld))))
    return CpuBudget(cores=c, load=ld, free=free, processes=max(1, int(processes)))


def available_memory_bytes() -> int:
    """Memory a new allocation may use: ``MemAvailable`` of ``/proc/meminfo``, capped by a
    cgroup v2 limit (``memory.max`` less ``memory.current``); 8 GiB where neither is readable."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        limit = (_CPU_MAX.parent / "memory.max").read_text().strip()
        used = int((_CPU_MAX.parent / "memory.current").read_text().strip())
        if limit != "max":
            avail = min(avail if avail is not None else 1 << 62, max(0, int(limit) - used))
    except (OSError, ValueError):
        pass
    return int(avail) if avail is not None else 8 << 30


def one_blas_thread() -> contextlib.AbstractContextManager:
    """BLAS on one thread inside the block (threadpoolctl; a no-op where it is missing).

    Many small matrix products (an assignment's ``200 x 200`` cost blocks) run several times
    slower with OpenBLAS's threads on a loaded machine: measured 3.8 s against 1.1 s CPU for
    ViVo on 40k rows (``benchmarks/bench_vivo.py``).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency; then BLAS keeps its own thread count
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")

