"""SSP 1.0 packages: a scenario exported as one, and one run as a scenario."""
