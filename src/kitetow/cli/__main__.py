"""``python -m kitetow.cli``."""

from kitetow.cli import main

main()
