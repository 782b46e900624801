"""Controllers and the closed loop of Fig. 9: design, loop, responses, analysis, the batch face."""
