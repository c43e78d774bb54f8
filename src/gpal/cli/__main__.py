"""``python -m gpal.cli``: the same as the ``gpal`` command."""

from gpal.cli import main

main()
