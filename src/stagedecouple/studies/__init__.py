"""Studies built on the loop: the paper's experiments, scan, robustness, sweeps."""
