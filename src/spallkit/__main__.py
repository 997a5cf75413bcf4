"""The command line's entry point (``python -m spallkit`` and the ``spallkit`` script).

Ctrl-C and SIGTERM are held while the command line's modules load (typer, rich: a few
tenths of a second), and acted on by its exit policy once it is in place
(:func:`spallkit.console.run`): an interrupt then ends the command with its one line and
exit code, never with a traceback from the middle of an import.
"""

import signal


def start() -> None:
    held: list[int] = []
    old = {}
    try:
        for s in (signal.SIGINT, signal.SIGTERM):
            old[s] = signal.signal(s, lambda signum, frame: held.append(signum))
    except ValueError:  # not the main thread: Python delivers no signals here anyway
        pass
    from .cli import main

    main(held=held if old else None)


if __name__ == "__main__":
    start()
