"""The paper's physics in SI units, with no I/O (sections 2-3 of the paper)."""
