"""The co-simulation: scenarios and their checks, the component types (FMUs through FMPy, the
signal blocks), the master loop and the compiled FMU step, and one run of them."""
