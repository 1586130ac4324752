"""The wdpr-cosim command line: one module per subcommand."""
