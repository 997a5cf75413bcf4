"""The paper's case study as a report."""
