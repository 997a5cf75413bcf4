"""The former path of the output helpers, for modules that still import them from here.

The helpers live in :mod:`spallkit.io.outputs` and :mod:`spallkit.io.writers`; import them
from there. This module only names them, so it sits in the io layer, not the ground.
"""

from .io.outputs import atomic_write, check_free_space
from .io.writers import write_csv

__all__ = ["atomic_write", "check_free_space", "write_csv"]
