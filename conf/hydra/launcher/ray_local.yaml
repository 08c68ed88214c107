# Ray on this machine: `gso-run -m experiment=fig4 hydra/launcher=ray_local`
# (needs `pip install hydra-ray-launcher==1.2.2`, the `ray` extra). For an existing cluster use
# hydra/launcher=ray hydra.launcher.ray.init.address=auto.
# The jobs' output comes back through Ray: gso-run sets RAY_COLOR_PREFIX=0 where stdout is not a
# terminal and RAY_DEDUP_LOGS=0, unless they are set (sims.runner.cli._ray_plain_output), and
# its last lines wait for Ray's stream (sims.runner.cli.ReportHint; docs/monitoring.md).
defaults:
  - ray
ray:
  init:
    num_cpus: null      # null = all cores
  remote:
    num_cpus: 1         # one core per job
