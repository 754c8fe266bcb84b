# Scene `uniform-sweep`: a batch sweep of the uniform-feed scene over the feed velocity
# (config/sweeps/uniform-feed-velocity.tsv); results in results/uniform-sweep/<case>/ and the
# table + plot across cases in results/uniform-sweep/sweep_summary.{csv,png}.
scene: uniform-sweep
feed:
  source: uniform
compaction:
  model: fem
fem:
  dimension: 2
  # as the uniform-feed scene: its 21 x 24 mesh and the steady state (a one-phase feed; the base
  # config's 61 x 40 mesh in periodic mode takes > 8 min per case). 3 cases in ~2 min on 2 cores.
  mesh: {inlet_ny: 21, n_axial: 24}
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300}
  solver: {tolerance: 1.0e-4, max_iterations: 40}
sweep:
  table: config/sweeps/uniform-feed-velocity.tsv
