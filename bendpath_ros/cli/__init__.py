"""The ``bendpath`` offline command."""
