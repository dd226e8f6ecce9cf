"""The ``dpm-ros`` umbrella command; one module per subcommand."""
