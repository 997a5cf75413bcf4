"""spallkit: size estimation of extended bearing raceway defects.

The model follows the multi-body nonlinear bearing model of the seed paper ("Bearing defect
size estimation for extended raceway defects"): kinematics (Eqs. 2-4), defect profile
(Eq. 5), Hertzian contact (Eqs. 7, 8, 11), equations of motion (Eqs. 9-14), quasi-static
load distribution (Eqs. 15, 16), stiffness (Eqs. 17, 20) and rigid-body modes (Eqs. 18-22).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("spallkit")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"
