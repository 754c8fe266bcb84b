# Scene `ci-3d-periodic`: the ci-3d chain with the 3-D FEM in physical time on the periodic DEM feed:
# spin-up under the period-mean feed, a settling pass at a long step, transient screw periods until
# the gap series repeats, then two recorded screw periods (the ribbon's screw-period pattern). An
# overlay on ci and ci-3d:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/ci-3d.yaml config/scenes/ci-3d-periodic.yaml --cores 2
# Measured on the flux-coupled ci point (rolls 20 rpm, gap 2 mm; FEM/DEM solid flow 0.992) on the
# 2-core VM, the FEM sharing the machine with the test suite: FEM 56 min (bridge + FEM + plots +
# ribbon ~65 min). 66 spin-up steps, 39 settling steps (9.75 s), periodic after 4 transient periods
# (cycle change: density 1.2e-3, pressure 5.2e-3; period mass imbalance 0.10 %), 7-17 Picard maps
# per step, no step above the solver tolerance. Recorded periods: mass in = out to 0.056 / 0.030 %,
# period-mean gap density 0.58162 / 0.58147 (a-priori balance 0.5891, -1.3 %), gap pressure
# 24.2 MPa, peak 32.5 MPa, roll force 6.08 kN, ribbon density 0.486-0.637. The spectral period of rho
# at the two edges is 1.35 +- 0.62 s and 1.32 +- 0.56 s against T_S = 1.25 s (two periods resolve
# no finer); the gap lags the inlet by 0.67 s (pressure) and 0.66 s (density). Both edges still move
# in phase (correlation 0.88, the left 0.024 denser; 0.994 on the former velocity-coupled point):
# a breathing of the whole width, not the paper's alternating left-right pattern (docs/decisions.md,
# "Known limits" in the README). The DEM + bridge of this chain make the
# committed inlet fixture tests/fixtures/ci3d_inlet/inlet_velocity.txt.
scene: ci-3d-periodic
fem:
  time:
    mode: periodic
    # T_S / 100: the ci DEM feed has 125 phases per screw period; 0.025 s samples them with a mean
    # inflow 1.14 % off the period mean (refused, workflow_scripts/fem/balance.py sampled_period_mean),
    # 0.0125 s with 1.2e-4
    step: 0.0125
    screw_periods: 2   # one period is too short for the ribbon's spectral period
    # the settling pass (freefem/common/settle_mean_feed.idp): without it the transient periods first
    # wear off the feed zone's physical-time excursion (measured: period mass imbalance 0.7 / 4.7 /
    # 7.1 / 5.6 % in periods 1-4, cycle-to-cycle change of the gap pressure 20-29 %)
    transient_settle_step: 0.25
    max_transient_periods: 20
    # DECISION 1e-2 (base 5e-3): on this feed the gap pressure's pointwise cycle-to-cycle change stops
    # falling at ~0.5-0.9 % (every step within the Picard tolerance 1e-4, median change 0.07 %, the
    # largest at the phase where the DEM inflow jumps), while the density's is 5e-4 and the period's
    # mass imbalance 0.16 %: the Picard tolerance's noise on the steep p_b(rho), not a drift.
    # Checked: fem.solver.tolerance 3e-5 brings the pressure's change to 2.6e-3 (periodic at 5e-3)
    # with the same record (gap density 0.72201 against 0.72200, gap pressure 43.065 against
    # 43.062 MPa), but 34 % more Picard maps per step, 49 % more wall time, and 5 steps that miss the
    # tighter tolerance within 40 maps.
    periodic_tolerance: 1.0e-2
  output: {vtk_every: 10}
