"""The module ``spallkit.cli`` registers ``spallkit paper`` from; see :mod:`.command`."""

from .command import paper_command

__all__ = ["paper_command"]
