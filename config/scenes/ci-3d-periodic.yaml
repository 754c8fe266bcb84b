# Scene `ci-3d-periodic`: the ci-3d chain with the 3-D FEM in physical time on the periodic DEM feed
# (issue #6 "time loop"): spin-up under the period-mean feed, a settling pass at a long step, transient
# screw periods until the gap series repeats, one recorded screw period (the snake pattern). An overlay
# on ci and ci-3d:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/ci-3d.yaml config/scenes/ci-3d-periodic.yaml --cores 2
# Measured (2026-12-14, 2-core VM, beside the CI suite and make demo): 27 min 19 s end to end (DEM
# 83 s, FEM 25 min 45 s): 46 spin-up steps, 59 settling steps (14.75 s), periodic after 4 transient
# periods (cycle change density 5e-4, pressure 5.1e-3, mass 0.21 %), recorded period: mass in = out
# to 0.17 %, period-mean gap density 0.7220 (balance 0.7336), width mean 0.698 ... 0.746 over the
# period, 13 Picard maps per step, no step above the tolerance. The DEM + bridge regenerate the
# ci-3d inlet fixture byte for byte. One recorded period is too short for the ribbon's spectral
# period (ribbon_summary.json says so): set fem.time.screw_periods 2 or more for that.
scene: ci-3d-periodic
fem:
  time:
    mode: periodic
    # T_S / 100: the ci DEM feed has 125 phases per screw period; 0.025 s samples them with a mean
    # inflow 1.14 % off the period mean (refused, workflow_scripts/mass_balance.sampled_period_mean),
    # 0.0125 s with 1.2e-4
    step: 0.0125
    screw_periods: 1
    # the settling pass (freefem/settle_mean_feed.idp): without it the transient periods first wear
    # off the feed zone's physical-time excursion (measured: period mass imbalance 0.7 / 4.7 / 7.1 /
    # 5.6 % in periods 1-4, cycle-to-cycle change of the gap pressure 20-29 %)
    transient_settle_step: 0.25
    max_transient_periods: 20
    # DECISION 1e-2 (base 5e-3): on this feed the gap pressure's pointwise cycle-to-cycle change stops
    # falling at ~0.8-0.9 % (measured: 10 / 2.8 / 1.2 / 0.79 / 0.92 % in periods 2-6, every step within
    # the Picard tolerance 1e-4, median change 0.07 %, the largest at the phase where the DEM inflow
    # jumps), while the density's is 5e-4 and the period's mass imbalance 0.16 %: the Picard
    # tolerance's noise on the steep p_b(rho), not a drift
    periodic_tolerance: 1.0e-2
  output: {vtk_every: 10}
