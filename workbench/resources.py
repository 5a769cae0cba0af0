"""Memory estimates checked before the workbench's large allocations.

A computation that would need more memory than the machine can give is refused *before* it
allocates, with what it would need, what is available and what to change (fewer samples, a
smaller order, decimation), instead of swapping for minutes and dying with ``MemoryError``.

The budget is half the memory the kernel reports as available (``MemAvailable`` on Linux,
physical memory elsewhere), or the environment variable ``WORKBENCH_MEMORY_LIMIT`` in bytes
(suffixes K, M, G accepted: ``WORKBENCH_MEMORY_LIMIT=2G``).
"""

from __future__ import annotations

import os

from .errors import ResourceError

__all__ = ["memory_budget", "check_memory", "format_bytes"]

#: Estimates up to this many bytes pass without asking the kernel (unless
#: ``WORKBENCH_MEMORY_LIMIT`` is set, which is always honoured).
SMALL_BYTES = 16 * 2**20

_SUFFIX = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def _available_bytes() -> int:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - exotic platforms
        return 8 * 2**30


def memory_budget() -> int:
    """The number of bytes one computation may allocate.

    Returns
    -------
    int
        ``WORKBENCH_MEMORY_LIMIT`` if set, else half the available memory.

    Raises
    ------
    ResourceError
        If ``WORKBENCH_MEMORY_LIMIT`` is not a byte count such as ``2G``.
    """
    text = os.environ.get("WORKBENCH_MEMORY_LIMIT", "").strip().upper().removesuffix("B")
    if not text:
        return _available_bytes() // 2
    number, suffix = (text[:-1], text[-1]) if text[-1] in _SUFFIX else (text, "")
    try:
        value = float(number) * _SUFFIX[suffix]
    except ValueError:
        value = -1.0
    if not value > 0 or value != value or value == float("inf"):
        raise ResourceError(f"WORKBENCH_MEMORY_LIMIT should be a positive byte count such as "
                            f"2G or 500M; got {os.environ['WORKBENCH_MEMORY_LIMIT']!r}.")
    return int(value)


def format_bytes(n: float) -> str:
    """``n`` bytes in a readable unit (``12.3 GiB``).

    Parameters
    ----------
    n : float
        A byte count.

    Returns
    -------
    str
    """
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def check_memory(nbytes: float, what, advice: str) -> None:
    """Refuse a computation needing more than :func:`memory_budget` bytes.

    Parameters
    ----------
    nbytes : float
        The estimate (a float, so that products of large sizes cannot overflow).
    what : str or callable
        The computation, for the message ("the Hankel matrices of 10000000 samples"), or a
        function of no argument returning it (called only to refuse: a hot path need not
        format it).
    advice : str
        What to change.

    Raises
    ------
    ResourceError
        If the estimate exceeds the budget.
    """
    if nbytes <= SMALL_BYTES and not os.environ.get("WORKBENCH_MEMORY_LIMIT", "").strip():
        return  # any machine has this; not worth reading /proc/meminfo for
    budget = memory_budget()
    if nbytes > budget:
        what = what() if callable(what) else what
        raise ResourceError(f"{what} would need about {format_bytes(nbytes)} of memory; "
                            f"{format_bytes(budget)} is available to one computation "
                            f"(WORKBENCH_MEMORY_LIMIT). {advice}")
