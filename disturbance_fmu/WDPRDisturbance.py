"""Slave script for pythonfmu's builder: the model identifier is the class name."""

from disturbance_fmu.slave import WDPRDisturbance  # noqa: F401
