# Scene `uniform-feed`: uniform axial inlet velocity, no DEM (stages 1-4 skipped).
# Plane strain: the feed does not vary across the width, so 2-D carries the answer.
scene: uniform-feed
feed:
  source: uniform
  # m/s. Mass balance decides it (docs/method.md §6): in plane strain rho_gap = rho_in U H / (omega R g),
  # so U = 0.002 m/s over the 6 cm inlet gives rho_gap = 0.573; Mazor's 0.5-1.5 cm/s (Fig. 8) is
  # the annular inflow under the flight, not a mean over the whole chamber section.
  uniform_velocity: 0.002
compaction:
  model: fem
fem:
  dimension: 2
  # A one-phase feed: the steady state is the answer (fem.time.mode steady). Mesh: 21 inlet nodes,
  # 24 graded roll-arc segments (4.8k velocity DOFs), finer than the CI mesh (11 x 16, the ci scene
  # and the tests): fem_solve converges in ~110 spin-up steps, 71 s on the 2-core VM (14-20 s
  # at 11 x 16). Off the refinement study's Richardson limit at 19 x 27 (close to this mesh): gap
  # density 0.01 %, gap pressure 3.7 % (11 x 16: 0.2 % and 7.6 %).
  # Knob ladder (docs/knobs.md): the fastest rung within 2 % of the 31 x 36 reference on gap density,
  # gap and peak pressure and roll force (0.14 of its time; gap pressure 1.6 %).
  mesh: {inlet_ny: 21, n_axial: 24}
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300}
  solver: {tolerance: 1.0e-4, max_iterations: 40}
