"""``python -m sarl_cli`` runs the same CLI as the ``sarl`` console script."""

from sarl_cli.cli import main

main()
