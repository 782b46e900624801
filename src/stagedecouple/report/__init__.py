"""reproduce: every figure and table of the paper, and report.html."""
