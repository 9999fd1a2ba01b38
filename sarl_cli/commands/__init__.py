"""One module per ``sarl`` command: its options, checked and turned into a config, and the one
stage call they make. :mod:`sarl_cli.cli` assembles them into the app."""
