"""The ``spallkit`` command line.

One error path: a :class:`~spallkit.errors.SpallkitError` (the user's mistake) prints one
line ``error: ...`` and exits with code 2; anything else is a bug, exits with code 1 and
asks for a report, with the traceback under ``--debug``. Ctrl-C prints one line saying
what was kept and exits with 130 (SIGTERM: 143); outputs are only ever renamed into place
when complete (:mod:`spallkit.io.outputs`). A reader that closes the pipe early (``| head``)
ends the command quietly, as Unix tools do. Destinations are checked before any work.

The commands live one per module (``model``, ``estimate``, ``diagnose``, ``paper``,
``parallel``, ``case``), each parsing its options, calling the API and rendering through
:mod:`spallkit.console`; importing them registers them on :data:`app`, in the order of
``spallkit --help``.
"""

from __future__ import annotations  # noqa: I001 - the commands register in --help's order

import sys

from ..console import run

# the commands register in the order of ``spallkit --help``
from . import model  # noqa: F401 - modes, simulate
from . import estimate  # noqa: F401 - estimate, calibrate
from . import diagnose  # noqa: F401 - diagnose
from . import paper  # noqa: F401 - paper
from . import parallel  # noqa: F401 - sweep, fleet
from . import case  # noqa: F401 - case template, case check
from ._app import FORMATS_HELP, _provenance, app, case_app

__all__ = ["FORMATS_HELP", "_provenance", "app", "case_app", "main", "spread_option_values"]


def spread_option_values(argv: list[str], command: str = "estimate",
                         option: str = "--baseline") -> list[str]:
    """``--baseline A B`` as ``--baseline A --baseline B``: the values after ``option`` of
    ``command`` up to the next option (click gives an option one value per flag).

    Examples
    --------
    >>> spread_option_values(["estimate", "r.csv", "--baseline", "a", "b", "--case", "m"])
    ['estimate', 'r.csv', '--baseline', 'a', '--baseline', 'b', '--case', 'm']
    """
    if command not in argv:
        return list(argv)
    out, i, after = [], 0, argv.index(command)
    while i < len(argv):
        out.append(argv[i])
        if i > after and argv[i] == option:
            j = i + 1
            while j < len(argv) and not argv[j].startswith("-"):
                if j > i + 1:
                    out.append(option)
                out.append(argv[j])
                j += 1
            i = j
            continue
        i += 1
    return out


def main(held: list[int] | None = None) -> None:
    """Console entry point with spallkit's error policy (:func:`spallkit.console.run`);
    ``held``: signals that came while the command line loaded (:mod:`spallkit.__main__`)."""
    sys.argv[1:] = spread_option_values(sys.argv[1:])
    run(app, held=held)
