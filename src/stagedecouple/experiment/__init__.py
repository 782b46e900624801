"""The FRF experiment: excitation, measurement, FRF type, identification."""
