"""Compiled numba kernels; each has a plain numpy twin that tests hold it equal to."""
