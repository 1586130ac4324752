"""The run log: the writer process, the messages and their records, the MCAP writer, the bulk
reader, recovery of a cut log, the in-memory log, and the live view (the same messages, served
while the run goes)."""
