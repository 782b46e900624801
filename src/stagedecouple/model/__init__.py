"""The stage model: parameters, plant, derivation."""
