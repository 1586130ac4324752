"""The co-simulation master and what surrounds it, one subpackage a concern:

- ``cosim``: scenarios, the component types, the master loop, one run;
- ``log``: the run log (writer process, records, MCAP, bulk reader, recovery) and the live view;
- ``report``: metrics, the paper's claims, figures, the report;
- ``sweep``: studies of many runs on Dask;
- ``commands``: the ``wdpr-cosim`` command line.

The component interface every component implements is ``component_api`` (below this package).
"""
