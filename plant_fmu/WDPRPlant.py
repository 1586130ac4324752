"""Slave script for pythonfmu's builder: the model identifier is the class name."""

from plant_fmu.slave import WDPRPlant  # noqa: F401
