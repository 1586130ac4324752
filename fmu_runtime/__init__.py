"""What every FMU of this project shares: a table-driven slave base class on top of pythonfmu's
``Fmi2Slave``, the FMI 2.0 C layer that runs it (``pyfmi2.c``), and the build step."""
