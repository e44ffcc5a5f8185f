"""The ``robur-opt`` command line: one module per subcommand group, registered in :mod:`robur_opt.cli.main`."""
