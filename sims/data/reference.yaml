# The numbers that gso-report draws beside ours (sims/report/data.py, load_reference). None of them is
# measured by this project. Each entry names the figure it is drawn in, the summary columns it
# stands beside (for the sweep figures), the protocol and the measure it was taken with, its
# source, its legend text after the source's label (optional), and how it is drawn (kind):
#   points        per x (the swept value) one value per run, one marker each;
#   mean_std      per x the mean ± std of the reference's runs (n of them), drawn like ours;
#   ranges        per x a [low, high] range, drawn as a bar;
#   vline         a vertical guide at x;
#   guides        horizontal guides over [from_s, to_s] of a time figure (to_s null: to its end);
#   after_switch  a shaded window [from_s, to_s] after each switch of k in a time figure, then
#                 a guide at then_v the new way up to the next switch.
# An entry of a time figure applies to the runs with guidance.gamma == gamma only.
# Velocities are in this project's convention: v > 0 is forward, the way k = 1 guides
# (docs/algorithm.md). The reference's own frame has k = 0 rolling towards +x, so
# v = -v_x(reference). Guided values are drawn as v·D, D = 2k - 1 (the speed the guided way).

sources:
  lpzrobots:
    label: reference (LPZRobots, ODE)
    text: >-
      the authors' simulation LPZRobots guidingCMC/Armband_new
      (github.com/georgmartius/lpzrobots, commit 7e1ef15e), run headless unchanged;
      see docs/fidelity.md
  lpzrobots_connections:
    label: reference (LPZRobots, ODE), l of m
    text: >-
      the same simulation with one change in a local copy: only the l equally spaced motors of
      gso_torch.teachers.coupled_motors keep their cross-motor source, the others' source lists
      are empty, so they are taught with their own last value (as the reference's
      CrossMotorCoupling teaches every motor without a source); see docs/fidelity.md
  lpzrobots_segments:
    label: reference (LPZRobots, ODE), m plates
    text: >-
      the same simulation with one change in a local copy: the ring has m plates
      (SliderWheelieConf segmNumber) instead of 13, with l = m; its servo (motor power 5, torque
      bound 50) is not scaled with m, as ours is above m = 13 (docs/robots.md); see docs/fidelity.md
  paper:
    label: paper (Martius & Herrmann 2011)
    text: the paper's text on its Fig. 6a (Martius & Herrmann, ECAL 2011)

entries:
  - id: fig4a_speed
    figure: fig4a
    columns: [mean_v_2nd_half]
    source: lpzrobots
    kind: points
    legend: 2nd-half v·D, 3 seeds × k = 0, 1 (v at γ_S = 0)
    protocol:
      robot: ARMBAND (the reference's SliderWheelie), ODE, 100 Hz
      m: 13
      controller: SeMoX + cross-motor coupling (threshold 0.4), c_init 0.5
      teacher: cross-motor, k fixed at 0 or at 1
      duration_s: 1200
      seeds: [1, 2, 3]
    measure: >-
      mean centre-of-mass velocity over the second half of the run (m/s), one value per seed;
      drawn as v·D for k = 0 and k = 1, as v at gamma 0
    note: >-
      At gamma 0 k has no effect (the runs of k = 0 and k = 1 are the same) and the sign is the
      run's own; in the reference's frame these runs read -0.23, -0.03, +0.33 m/s along +x.
    data:
      - {x: 0.0, k: null, values: [0.23, 0.03, -0.33]}
      - {x: 0.001, k: 1, values: [0.59, 0.72, 0.79]}
      - {x: 0.001, k: 0, values: [-0.80, -0.67, -0.50]}
      - {x: 0.003, k: 1, values: [0.73, 0.86, 0.69]}
      - {x: 0.003, k: 0, values: [-0.84, -0.72, -0.75]}
      - {x: 0.01, k: 1, values: [2.90, 2.91, 2.88]}
      - {x: 0.01, k: 0, values: [-2.99, -2.81, -2.99]}

  - id: fig4a_start
    figure: fig4a
    columns: [tts]
    source: lpzrobots
    kind: ranges
    legend: start, 10-s speed > 0.5 m/s for 30 s (range)
    protocol:
      robot: ARMBAND (the reference's SliderWheelie), ODE, 100 Hz
      m: 13
      controller: SeMoX + cross-motor coupling (threshold 0.4), c_init 0.5
      teacher: cross-motor, k fixed at 0 or at 1
      duration_s: 1200
      seeds: [1, 2, 3]
    measure: >-
      start (s): the first t at which the 10-s-window speed exceeds 0.5 m/s for 30 s, the
      range over the runs; a stricter start than our tts (10-s mean of v·D above 0.2 m/s)
    data:
      - {x: 0.0, range: [580, 1034]}
      - {x: 0.001, range: [200, 330]}
      - {x: 0.003, range: [57, 125]}
      - {x: 0.01, range: [40, 96]}

  - id: fig4b_course
    figure: fig4b
    gamma: 0.003
    source: lpzrobots
    kind: guides
    protocol:
      robot: ARMBAND (the reference's SliderWheelie), ODE, 100 Hz
      m: 13
      controller: SeMoX + cross-motor coupling (threshold 0.4), c_init 0.5
      teacher: cross-motor, k fixed
      duration_s: 1200
      seeds: [1, 2, 3]
    measure: v's mean over a minute (m/s, the guided way), read off the reference's runs
    data:
      - {from_s: 180, to_s: 360, v: 1.9, label: overshoot to about 1.9 m/s in minutes 3-6}
      - {from_s: 360, to_s: null, v: 0.8, label: then near 0.8 m/s}

  - id: fig5b_reversal
    figure: fig5b
    gamma: 0.003
    source: lpzrobots
    kind: after_switch
    protocol:
      robot: ARMBAND (the reference's SliderWheelie), ODE, 100 Hz
      m: 13
      controller: SeMoX + cross-motor coupling (threshold 0.4), c_init 0.5
      teacher: cross-motor, k switched 0 <-> 1 every 5 min
      duration_s: 1200
      seeds: [1, 2, 3]
    measure: >-
      time from a switch of k until the ring rolls the new way (s), the range over 9 of 9
      switches; then about then_v m/s the new way
    data: {from_s: 27, to_s: 47, then_v: 2.0}

  - id: fig6a_full_performance
    figure: fig6a
    columns: [dist, tts]
    source: paper
    kind: vline
    legend: full performance from l ≈ 8
    protocol:
      robot: ARMBAND
      m: 13
      controller: SeMoX + cross-motor coupling, l of m connections
      teacher: cross-motor, k = 1, gamma 0.003
      duration_s: 600
      seeds: 20 per l
    measure: the paper's claim "full performance from about l = 8"
    data: {x: 8}

  - id: fig6a_reference_dist
    figure: fig6a
    columns: [dist]
    source: lpzrobots_connections
    kind: mean_std
    protocol:
      robot: ARMBAND (the reference's SliderWheelie), ODE, 100 Hz
      m: 13
      controller: SeMoX + cross-motor coupling (threshold 0.4), c_init 0.5
      teacher: cross-motor, k = 1, gamma 0.003, l of the 13 motors coupled (equally spaced)
      duration_s: 600
      seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
    legend: dist, mean ± std of 20 runs per l
    measure: >-
      dist: the integral of v over the run in segment lengths (0.4 m), v the centre of mass's
      speed along the reference's -x (its k = 1 direction); mean ± std over the n runs
      (python -m benchmarks.reference_sweep)
    data:
      - {x: 0, mean: 26.7, std: 53.9, n: 20}
      - {x: 1, mean: 65.6, std: 125.7, n: 20}
      - {x: 2, mean: 41.9, std: 142.8, n: 20}
      - {x: 3, mean: 55.4, std: 123.1, n: 20}
      - {x: 4, mean: 73.2, std: 199.2, n: 20}
      - {x: 5, mean: 138.4, std: 224, n: 20}
      - {x: 6, mean: 276, std: 190.2, n: 20}
      - {x: 7, mean: 460.2, std: 222.7, n: 20}
      - {x: 8, mean: 498.8, std: 313.9, n: 20}
      - {x: 9, mean: 884.5, std: 294.9, n: 20}
      - {x: 10, mean: 876.3, std: 208.1, n: 20}
      - {x: 11, mean: 1170, std: 137.8, n: 20}
      - {x: 12, mean: 1261, std: 121.5, n: 20}
      - {x: 13, mean: 1406.3, std: 107.8, n: 20}

  - id: fig6a_reference_tts
    figure: fig6a
    columns: [tts]
    source: lpzrobots_connections
    kind: mean_std
    protocol:
      robot: ARMBAND (the reference's SliderWheelie), ODE, 100 Hz
      m: 13
      controller: SeMoX + cross-motor coupling (threshold 0.4), c_init 0.5
      teacher: cross-motor, k = 1, gamma 0.003, l of the 13 motors coupled (equally spaced)
      duration_s: 600
      seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
    legend: tts, mean ± std of the runs that started
    measure: >-
      tts (s): the first t at which the 10-s mean of v·D exceeds 0.2 m/s, as ours; mean ± std
      over the n runs that started, of the l's runs (python -m benchmarks.reference_sweep)
    data:
      - {x: 0, mean: 357.3, std: 109.5, n: 13, of: 20}
      - {x: 1, mean: 378.4, std: 112.9, n: 14, of: 20}
      - {x: 2, mean: 306.8, std: 87.5, n: 20, of: 20}
      - {x: 3, mean: 362.5, std: 127.5, n: 16, of: 20}
      - {x: 4, mean: 356.3, std: 128.1, n: 16, of: 20}
      - {x: 5, mean: 242.6, std: 102, n: 18, of: 20}
      - {x: 6, mean: 202.8, std: 57.2, n: 19, of: 20}
      - {x: 7, mean: 210.6, std: 30.9, n: 20, of: 20}
      - {x: 8, mean: 205.5, std: 45.4, n: 20, of: 20}
      - {x: 9, mean: 142.2, std: 24.6, n: 20, of: 20}
      - {x: 10, mean: 191.3, std: 51.1, n: 20, of: 20}
      - {x: 11, mean: 109, std: 20.7, n: 20, of: 20}
      - {x: 12, mean: 109.8, std: 28.8, n: 20, of: 20}
      - {x: 13, mean: 79, std: 14.8, n: 20, of: 20}

  - id: fig6b_reference_dist
    figure: fig6b
    columns: [dist]
    source: lpzrobots_segments
    kind: mean_std
    protocol:
      robot: ARMBAND (the reference's SliderWheelie), ODE, 100 Hz, m plates, its servo unscaled
      m: [6, 8, 10, 13, 16, 20, 25, 30]
      controller: SeMoX + cross-motor coupling (threshold 0.4), c_init 0.5
      teacher: cross-motor, k = 1, gamma 0.003, l = m
      duration_s: 600
      seeds: 1-20 for m <= 20, 1-5 for larger m (each run of a 25-plate ring or larger costs minutes of a core here)
    legend: dist, mean ± std of the runs per m
    measure: >-
      dist: the integral of v over the run in segment lengths (0.4 m), v the centre of mass's
      speed along the reference's -x (its k = 1 direction); mean ± std over the n runs
      (python -m benchmarks.reference_sweep --pattern 'm(\d+)_s\d+')
    data:
      - {x: 6, mean: 619.8, std: 267.5, n: 20}
      - {x: 8, mean: 1176.7, std: 364.7, n: 20}
      - {x: 10, mean: 869.1, std: 296.8, n: 20}
      - {x: 13, mean: 1406.3, std: 107.8, n: 20}
      - {x: 16, mean: 1650.4, std: 492.4, n: 20}
      - {x: 20, mean: 239.9, std: 242.7, n: 20}
      - {x: 25, mean: 0.1, std: 0.2, n: 5}
      - {x: 30, mean: 0, std: 0.2, n: 5}

  - id: fig6b_reference_tts
    figure: fig6b
    columns: [tts]
    source: lpzrobots_segments
    kind: mean_std
    protocol:
      robot: ARMBAND (the reference's SliderWheelie), ODE, 100 Hz, m plates, its servo unscaled
      m: [6, 8, 10, 13, 16, 20, 25, 30]
      controller: SeMoX + cross-motor coupling (threshold 0.4), c_init 0.5
      teacher: cross-motor, k = 1, gamma 0.003, l = m
      duration_s: 600
      seeds: 1-20 for m <= 20, 1-5 for larger m (each run of a 25-plate ring or larger costs minutes of a core here)
    legend: tts, mean ± std of the runs that started
    measure: >-
      tts (s): the first t at which the 10-s mean of v·D exceeds 0.2 m/s, as ours; mean ± std
      over the n runs that started, of the m's runs (python -m benchmarks.reference_sweep); no
      point where none started
    data:
      - {x: 6, mean: 275.8, std: 55.8, n: 20, of: 20}
      - {x: 8, mean: 225.1, std: 59.9, n: 20, of: 20}
      - {x: 10, mean: 234.8, std: 54.1, n: 20, of: 20}
      - {x: 13, mean: 79, std: 14.8, n: 20, of: 20}
      - {x: 16, mean: 16.1, std: 18.6, n: 20, of: 20}
      - {x: 20, mean: 313.9, std: 14.8, n: 20, of: 20}
