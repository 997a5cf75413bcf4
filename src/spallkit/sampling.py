"""The one Nyquist margin: how close to half the sample rate an analysis may reach.

The anti-alias filters of acquisition systems pass flat to a little below half the sample
rate and roll off above it, so the last part of a record's spectrum is attenuated and may
hold what the filter let alias. Every analysis band of spallkit (the diagnosis, the
estimator's mode band, the calibration's search bands and transfer-path band, the
low-pass before angular resampling) therefore ends at :data:`NYQUIST_FRACTION` of the
sample rate. A use that needs another margin derives it from this one and says why.

Examples
--------
>>> NYQUIST_FRACTION * 51200.0  # the top of an analysis band at 51.2 kHz, Hz
23040.0
"""

#: Analysis bands end at this fraction of the sample rate: 0.9 of the Nyquist frequency.
NYQUIST_FRACTION = 0.45
