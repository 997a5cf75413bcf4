"""spallkit: size estimation of extended bearing raceway defects.

The model follows the multi-body nonlinear bearing model of the seed paper ("Bearing defect
size estimation for extended raceway defects"): kinematics (Eqs. 2-4), defect profile
(Eq. 5), Hertzian contact (Eqs. 7, 8, 11), equations of motion (Eqs. 9-14), quasi-static
load distribution (Eqs. 15, 16), stiffness (Eqs. 17, 20) and rigid-body modes (Eqs. 18-22).

The public API is this module's names; the subpackages group the code by role:
:mod:`spallkit.model` (the paper's physics, SI, no I/O), :mod:`spallkit.signal` (signal
processing on plain numbers), :mod:`spallkit.io` (recordings in every format),
:mod:`spallkit.diagnose` (which part is failing), :mod:`spallkit.estimator` (the
inverse problem), :mod:`spallkit.paper` (the case study), :mod:`spallkit.sweep`
(parameter sweeps on Dask) and :mod:`spallkit.fleet` (many machines' recordings on
Dask). Names are imported on first use, so that ``import spallkit`` and the command line
start fast.

Examples
--------
>>> import spallkit
>>> case = spallkit.paper_case()
>>> case.bearing.n_balls
9
"""

from importlib import import_module

# public name -> module that defines it
_API = {
    "Case": "spallkit.model.params",
    "load_case": "spallkit.casefile",
    "paper_case": "spallkit.casefile",
    "simulate": "spallkit.model.dynamics",
    "simulate_batch": "spallkit.model.dynamics",
    "modal_analysis": "spallkit.model.modes",
    "Signal": "spallkit.io",
    "read_signal": "spallkit.io",
    "diagnose": "spallkit.diagnose",
    "DiagnosisResult": "spallkit.diagnose",
    "BearingGeometry": "spallkit.model.bearing",
    "fault_bands": "spallkit.diagnose",
    "estimate_defect": "spallkit.estimator.estimate",
    "EstimateResult": "spallkit.estimator.result",
    "EstimatorSettings": "spallkit.estimator.settings",
    "run_paper": "spallkit.paper",
    "run_sweep": "spallkit.sweep",
    "run_fleet": "spallkit.fleet",
    "trend": "spallkit.fleet",
    "SpallkitError": "spallkit.errors",
}

__all__ = sorted(_API)


def _version() -> str:
    # importlib.metadata costs ~40 ms, a tenth of a command's start-up: only when asked
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("spallkit")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0.0.0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    if name in _API:
        value = getattr(import_module(_API[name]), name)
        globals()[name] = value  # later lookups skip this function
        return value
    raise AttributeError(f"module 'spallkit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
