"""Compiled numba kernels; each has a plain numpy twin that tests hold it equal to.

- :mod:`.newton`: quasi-static Newton solve of Eq. (15);
- :mod:`.layout`: the parameter vector of the kernels below;
- :mod:`.kinematics`: cage and defect angles (Eqs. 3, 5), their sines and cosines;
- :mod:`.motion`: right-hand side of Eq. (9);
- :mod:`.dop853`: the Dormand-Prince 8(5,3) integrator with dense output and event location
  (what ``simulate`` uses; coefficients in :mod:`.dop853_tableau`, dense output and event
  location in :mod:`.events`).

The integrator is tested against scipy's ``solve_ivp`` on the numpy twin of the
right-hand side (``tests/model/test_dynamics.py``) rather than against a twin of its own.

Numba invalidates the on-disk cache of a function only when its own file changes, not when
a function it compiled in from another file does (a documented numba limitation): after an
edit of ``motion.py`` the integrator's cache would still run the old right-hand side. So
on import the package stamps its kernels' sources and drops its cache files when the stamp
changes (not with ``NUMBA_CACHE_DIR`` set: a cache placed there is the user's to manage).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def _drop_stale_caches() -> None:
    here = Path(__file__).parent
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(here.glob("*.py"))))
    stamp = here / "__pycache__" / "kernels.sha256"
    try:
        if stamp.read_text() == digest.hexdigest():
            return
    except OSError:
        pass
    try:  # a read-only install keeps its sources, and numba then caches elsewhere
        for cached in stamp.parent.glob("*.nb[ic]"):
            cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        pass


_drop_stale_caches()
