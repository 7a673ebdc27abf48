"""Subcommands of the ``qlap`` console script (see :mod:`app.cli`)."""
