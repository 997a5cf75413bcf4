"""Memory budgets: how much this machine has free, and how long a piece of a streamed
output may be.

An output longer than memory is written in consecutive pieces (:mod:`.writers`); each
piece holds at most :data:`PIECE_BYTES`, or a quarter of the memory available if that is
less, so that the piece being computed, the one being written and the writers'
temporaries fit together.

Examples
--------
>>> piece_samples(1000.0, 10)  # a short record is one piece
10
>>> piece_samples(2.0 ** 27, 10**6) >= 2  # never fewer than two samples
True
"""

from __future__ import annotations

import os

#: Largest piece of a streamed output, in bytes (256 MiB).
PIECE_BYTES = 2.0 ** 28


def available_bytes() -> float | None:
    """Memory available to a new process without swapping, in bytes (Linux's
    ``MemAvailable``, else the free physical pages), or None where neither is known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def piece_samples(bytes_per_sample: float, n_samples: int) -> int:
    """Samples per piece of an output of ``n_samples`` that costs ``bytes_per_sample``:
    at most :data:`PIECE_BYTES` of memory, or a quarter of what is available."""
    free = available_bytes()
    budget = min(PIECE_BYTES, free / 4.0) if free is not None else PIECE_BYTES
    return int(max(2, min(n_samples, budget // bytes_per_sample)))
