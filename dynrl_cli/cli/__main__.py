"""``python -m dynrl_cli.cli``: the ``dynrl`` command."""

from dynrl_cli.cli import entry

entry()
