# Scene `ci-3d-periodic`: the ci-3d chain with the 3-D FEM in physical time on the periodic DEM feed:
# spin-up under the period-mean feed, a settling pass at a long step, transient screw periods until
# the gap series repeats, then two recorded screw periods (the ribbon's screw-period pattern). An
# overlay on ci and ci-3d:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/ci-3d.yaml config/scenes/ci-3d-periodic.yaml --cores 2
# The numbers below were measured on the former ci operating point (rolls 27 rpm, gap 2.25 mm,
# velocity coupling: the FEM took in 1.86 x the DEM's solid flow); on the flux-coupled feed at 20 rpm /
# 2 mm the spin-up and settling reach gap density 0.583 (balance 0.589) and the periodic record is to
# be remeasured. Former measurement on the 2-core VM: ~36 min for bridge + FEM + plots + ribbon
# (FEM ~35 min). 66 spin-up steps, 38 settling steps (9.5 s), periodic after 6 transient periods
# (cycle change: density 9.5e-4, pressure 5.9e-3; period mass imbalance 0.03 %), 13 Picard maps per
# step, no step above the solver tolerance. Recorded periods: mass in = out to 0.065 / 0.085 %,
# period-mean gap density 0.72169 / 0.72182 (a-priori balance 0.7336), ribbon density 0.684-0.752.
# The ribbon's spectral period of rho at the two edges is 1.268 +- 0.50 s and 1.264 +- 0.48 s
# against T_S = 1.25 s (two periods resolve no finer); the gap lags the inlet by 0.34 s (density)
# and 0.35 s (pressure). Both edges move in phase (correlation 0.994; the left runs 0.009 denser):
# a breathing of the whole width, not the paper's alternating left-right pattern
# (docs/decisions.md, "Known limits" in the README). The DEM + bridge of this chain make the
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
