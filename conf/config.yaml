# gso-run: the top-level config. Typed by sims.runner.config.RunConfig (run_schema).
# Groups: robot (sims/robots), controller, teacher, experiment (a paper figure or the demo).
defaults:
  - run_schema
  - robot: armband
  - controller: semox
  - teacher: cross_motor
  - _self_
  - experiment: null
  - override hydra/launcher: joblib   # used by -m only: local parallel jobs (n_jobs = cores)
  - override hydra/help: gso_run      # gso-run --help (conf/hydra/help/gso_run.yaml)

experiment_name: default
duration: 60.0          # simulated seconds
seed: 0
batch_size: 1           # robots per process (one batched agent); robot i gets seed + i
workers: null           # processes the batch is split over (null: one per core, 1 under -m; docs/running.md)
guidance:
  gamma: ${gso_gamma_start:${guidance.adapt}}   # guidance factor γ (γ_S for ARMBAND), >= 0; not given: 0 (0.003 with guidance.adapt=true)
  gammas: null          # per-robot γ of a batched run (length batch_size)
log_every: 10           # control steps per TensorBoard dump (0.1 s)
figure_every: 60.0      # simulated s between figures (C heat map, trajectory)
checkpoint_every: 300.0 # simulated s between checkpoints (SIGKILL loses at most this); 0 = at the end only
timeseries_every: 10    # decimation of x, y in timeseries.npz
progress: true
resume: false           # continue the run in hydra.run.dir from its checkpoint (docs/reliability.md)
replay: null            # a run dir: reapply its events.jsonl at the same control steps (docs/running.md)
live:                   # the live page (live=true is short for live.enabled=true; docs/running.md)
  enabled: false        # serve the page while the run goes on
  host: 127.0.0.1       # the interface it binds (another than localhost needs the token)
  port: 8080            # TCP port, 1 ... 65535
  token: null           # access token of the page and its API; null: generated off localhost
  update_hz: 20.0       # page updates per wall-clock second
# faults.*: bounds of the fault checks after each dump (a robot beyond one is stopped) and
# faults.min_free_mb; keys and defaults: sims.runner.faults.FaultBounds, sims.runner.config.FaultConfig

hydra:
  output_subdir: ${gso_hydra_subdir:${resume}}   # .hydra; none on resume (the run dir is kept)
  job:
    chdir: false
  run:
    dir: outputs/${experiment_name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${experiment_name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${gso_job_name:${hydra.job.num},${hydra.job.override_dirname}}   # e.g. gamma=0.003,seed=2
  callbacks:
    report_hint:   # a multirun's last line: the gso-report command for its sweep
      _target_: sims.runner.cli.ReportHint
