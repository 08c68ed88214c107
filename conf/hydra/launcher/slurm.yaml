# Slurm through submitit: `gso-run -m experiment=fig4 hydra/launcher=slurm`
# (needs `pip install hydra-submitit-launcher==1.2.0`, the `slurm` extra). One CPU per job: each
# job is one process stepping B robots. Adjust partition/time to your cluster on the command line,
# e.g. hydra.launcher.partition=cpu hydra.launcher.timeout_min=120.
defaults:
  - submitit_slurm
cpus_per_task: 1
tasks_per_node: 1
mem_gb: 4
timeout_min: 60
array_parallelism: 64
