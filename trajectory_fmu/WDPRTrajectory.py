"""Slave script for pythonfmu's builder: the model identifier is the class name."""

from trajectory_fmu.slave import WDPRTrajectory  # noqa: F401
