"""Compiled numba kernels; each has a plain numpy twin that tests hold it equal to.

- :mod:`.newton`: quasi-static Newton solve of Eq. (15);
- :mod:`.motion`: right-hand side of Eq. (9) and the layout of its parameter vector;
- :mod:`.dop853`: the Dormand-Prince 8(5,3) integrator with dense output and event location
  (what ``simulate`` uses; its coefficients in :mod:`.dop853_tableau`);
- :mod:`.dopri5`: the Dormand-Prince 5(4) integrator with dense output.

The integrators are tested against scipy's ``solve_ivp`` on the numpy twin of the
right-hand side (``tests/test_dynamics.py``) rather than against a twin of their own.
"""
