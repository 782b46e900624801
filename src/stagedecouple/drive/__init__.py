"""Thrust distribution: complementary filters and drives."""
