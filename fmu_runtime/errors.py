"""The error a slave raises for a call the importer got wrong. The C layer turns it into
fmi2Error with the message logged; every other exception becomes fmi2Error with its traceback."""


class FmiCallError(ValueError):
    """A bad FMI call: wrong value, wrong value reference, wrong time or out of sequence."""
