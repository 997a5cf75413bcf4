"""Calibration of the model from a machine's own records (beyond the paper)."""
