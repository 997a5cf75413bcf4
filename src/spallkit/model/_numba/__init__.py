"""Compiled numba kernels; each has a plain numpy twin that tests hold it equal to.

- :mod:`.newton`: quasi-static Newton solve of Eq. (15);
- :mod:`.motion`: right-hand side of Eq. (9) and the layout of its parameter vector;
- :mod:`.dopri5`: the Dormand-Prince 5(4) integrator with dense output.
"""
