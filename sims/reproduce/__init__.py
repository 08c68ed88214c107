"""``gso-reproduce``: every figure of the paper at its size in one command (docs/reproduction/README.md).

- :mod:`sims.reproduce.plan`: every figure's runs from ``conf/experiment/<figure>.yaml``
  (:func:`~sims.reproduce.plan.build_plan`), each a :class:`~sims.reproduce.plan.Task` with its
  robot-seconds and cost class;
- :mod:`sims.reproduce.calibrate`: the cost factor of each class measured by a short run on this
  machine (cached in the output directory), the predicted wall time (:func:`~sims.reproduce.calibrate.estimate`);
- :mod:`sims.reproduce.schedule`: the runs as ``gso-run`` processes on N workers, longest first,
  one progress bar, resumable (:func:`~sims.reproduce.schedule.schedule`);
- :mod:`sims.reproduce.cli`: the command line (``gso-reproduce``, ``python -m sims.reproduce``).
"""
