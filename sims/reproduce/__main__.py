"""``python -m sims.reproduce ...`` is ``gso-reproduce ...``."""

from .cli import main

main()
