"""Slave script for pythonfmu's builder: the model identifier is the class name."""

from controller_fmu.slave import RBFAdaptivePD  # noqa: F401
