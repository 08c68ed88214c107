"""``python -m sims.report SWEEP_DIR ...`` is ``gso-report SWEEP_DIR ...``."""

from .cli import main

main()
