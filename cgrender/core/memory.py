"""Memory available to this process, for checks made before a big allocation.

A render or texture that cannot fit must be refused up front with the figure (exit 2),
not end in ``MemoryError`` after minutes or in the kernel's OOM killer taking the
process (and, on a CI runner, its neighbours) down.

``available_bytes()`` is the smaller of

* ``MemAvailable`` of ``/proc/meminfo`` (Linux's estimate of memory that can be given to
  new allocations without swapping), and
* the cgroup v2 limit ``memory.max`` minus ``memory.current`` of this process's cgroup
  (a container or CI job limit), when there is one;

``None`` where neither is known (not Linux): callers then skip the check.
``CGRENDER_MEMORY_LIMIT`` (bytes, or with a K/M/G suffix) overrides both, for tests and
for operators who want a stricter budget.
"""
from __future__ import annotations

import os
from pathlib import Path


def _parse_size(text: str) -> int | None:
    t = text.strip().upper().removesuffix("B")
    mult = 1
    for suffix, m in (("K", 2**10), ("M", 2**20), ("G", 2**30), ("T", 2**40)):
        if t.endswith(suffix):
            t, mult = t[:-1], m
            break
    try:
        return int(float(t) * mult)
    except ValueError:
        return None


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_available() -> int | None:
    try:
        rel = None
        for line in Path("/proc/self/cgroup").read_text().splitlines():
            if line.startswith("0::"):
                rel = line[3:].strip()
        if rel is None:
            return None
        d = Path("/sys/fs/cgroup") / rel.lstrip("/")
        limit = (d / "memory.max").read_text().strip()
        if limit == "max":
            return None
        return int(limit) - int((d / "memory.current").read_text().strip())
    except (OSError, ValueError):
        return None


def available_bytes() -> int | None:
    """Bytes this process can still allocate (see the module docstring), or None."""
    env = os.environ.get("CGRENDER_MEMORY_LIMIT")
    if env:
        v = _parse_size(env)
        if v is not None:
            return v
    known = [v for v in (_meminfo_available(), _cgroup_available()) if v is not None]
    return min(known) if known else None


def fmt_bytes(n: float) -> str:
    """1536 -> '1.5 KiB' (binary units)."""
    for unit, m in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if abs(n) >= m:
            return f"{n / m:.3g} {unit}"
    return f"{int(n)} B"
