# Ray on this machine: `gso-run -m experiment=fig4 hydra/launcher=ray_local`
# (needs `pip install hydra-ray-launcher==1.2.2`, the `ray` extra). For an existing cluster use
# hydra/launcher=ray hydra.launcher.ray.init.address=auto.
defaults:
  - ray
ray:
  init:
    num_cpus: null      # null = all cores
  remote:
    num_cpus: 1         # one core per job
