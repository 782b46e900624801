"""Figures: each module takes results and returns matplotlib Figures."""
