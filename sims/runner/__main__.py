"""``python -m sims.runner ...`` is ``gso-run ...``."""

from .cli import main

main()
