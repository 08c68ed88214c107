# `gso-run --help` (hydra/help): the groups are listed by sims.runner.cli (resolver gso_help_groups).
app_name: gso-run
header: |-
  gso-run: guided self-organisation of robot behaviour (Martius & Herrmann, ECAL 2011).
  Runs a simulated robot (ARMBAND, TWOWHEELED) under a self-organising controller and a
  teacher, and writes TensorBoard logs, metrics.json, timeseries.npz and run.png into its run dir.

  Usage: gso-run [-m] [group=option ...] [key=value ...]
footer: |-
  More: docs/running.md (keys, outputs, sweeps), docs/monitoring.md (TensorBoard).
  Hydra's own flags (--cfg, --resolve, -m, --info, ...): gso-run --hydra-help
template: |-
  ${hydra.help.header}

  == Config groups (group=option) ==
  ${gso_help_groups:}

  == Main keys (key=value) ==
    duration=60             simulated seconds
    seed=0                  random seed (robot b of a batch gets seed + b)
    guidance.gamma=0.0      guidance factor γ (γ_S for ARMBAND), >= 0
    teacher.k=1             cross-motor shift (-1, 0, 1; 1 = forward)
    batch_size=1            robots in one batched agent (robot b in lane b)
    workers=null            processes the batch is split over (null: one per core; 1 under -m)
    figure_every=60         simulated s between the C heat map and trajectory images
    hydra.run.dir=DIR       the run dir (default outputs/<experiment_name>/<date>)

  == Examples ==
    gso-run experiment=demo                                   # ARMBAND rolls forward, 4 min
    gso-run robot=twowheeled teacher=pairwise guidance.gamma=0.01 duration=120
    gso-run robot=armband robot.segments=13 teacher.k=1 guidance.gamma=0.003 seed=7
    gso-run --cfg job experiment=fig5                         # print the resolved config only
    gso-run -m experiment=fig4_quick                          # a sweep, then: gso-report <its dir>
    tensorboard --logdir outputs/                             # watch the runs

  ${hydra.help.footer}
