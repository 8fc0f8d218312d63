"""``python -m sysid``: the command line."""

from .cli import main

main()
