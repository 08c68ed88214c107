"""The runner: configs, the closed loop, checkpoints, fault checks, logging and ``gso-run``.

- :mod:`sims.runner.config`: the config schemas and :func:`~sims.runner.config.validate`;
- :mod:`sims.runner.loop`: :func:`~sims.runner.loop.simulate`, the closed loop of one run;
- :mod:`sims.runner.checkpoint`: the motor log, checkpoint files, resume checks;
- :mod:`sims.runner.faults`: the fault checks (bounds, keys, defaults);
- :mod:`sims.runner.recorder`: TensorBoard and the output files;
- :mod:`sims.runner.cli`: ``gso-run`` (the Hydra app) and :func:`~sims.runner.cli.run`.
"""
