# Scene `ci-3d-periodic`: the ci-3d chain with the 3-D FEM in physical time on the periodic DEM feed
# (issue #6 "time loop"): spin-up under the period-mean feed, a settling pass at a long step, transient
# screw periods until the gap series repeats, two recorded screw periods (the snake pattern). An overlay
# on ci and ci-3d:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/ci-3d.yaml config/scenes/ci-3d-periodic.yaml --cores 2
# Rerun with the wall-friction cap at the mean stress (session 7, forms.idp; 2026-12-14, beside the CI
# suite and another scene): 35 min 29 s for bridge + FEM + plots + ribbon (FEM 2125 s). 66 spin-up
# steps, 38 settling steps (9.5 s), periodic after 6 transient periods (density 9.5e-4, pressure
# 5.9e-3, mass 0.03 %), 13.0 Picard maps per step, no step above the tolerance. Recorded periods: mass
# in = out to 0.065 / 0.085 %, period-mean gap density 0.72169 / 0.72182; the ribbon's spectral
# period of rho at the edges 1.268 +- 0.50 s and 1.264 +- 0.48 s (T_S 1.25 s); gap lags the inlet by
# 0.34 s (density) and 0.35 s (pressure); both edges in phase (correlation 0.994), left denser by
# 0.009 on average. The measurements below are of the session-5 cap p + 2/3 q_yield:
# Measured (2026-12-14, 2-core VM, each run beside one other): first with one recorded period,
# 27 min 19 s end to end (DEM 83 s, FEM 25 min 45 s); then this file (two recorded periods), FEM +
# plots + ribbon rerun in 27 min 24 s. 46 spin-up steps, 59 settling steps (14.75 s), periodic
# after 4 transient periods (cycle change density 5e-4, pressure 5.1e-3, mass 0.21 %), 13 Picard
# maps per step, no step above the tolerance. Recorded periods: mass in = out to 0.17 / 0.15 %,
# period-mean gap density 0.72200 / 0.72184 (balance 0.7336), width mean 0.698 ... 0.746 over a
# period; the ribbon's spectral period of rho at the edges 1.268 +- 0.50 s and 1.265 +- 0.48 s
# (T_S = 1.25 s; two periods resolve little), the gap 0.34 s behind the inlet. The DEM + bridge
# regenerate the ci-3d inlet fixture byte for byte.
scene: ci-3d-periodic
fem:
  time:
    mode: periodic
    # T_S / 100: the ci DEM feed has 125 phases per screw period; 0.025 s samples them with a mean
    # inflow 1.14 % off the period mean (refused, workflow_scripts/mass_balance.sampled_period_mean),
    # 0.0125 s with 1.2e-4
    step: 0.0125
    screw_periods: 2   # one period is too short for the ribbon's spectral period
    # the settling pass (freefem/settle_mean_feed.idp): without it the transient periods first wear
    # off the feed zone's physical-time excursion (measured: period mass imbalance 0.7 / 4.7 / 7.1 /
    # 5.6 % in periods 1-4, cycle-to-cycle change of the gap pressure 20-29 %)
    transient_settle_step: 0.25
    max_transient_periods: 20
    # DECISION 1e-2 (base 5e-3): on this feed the gap pressure's pointwise cycle-to-cycle change stops
    # falling at ~0.5-0.9 % (measured before the hold of the pass: 10 / 2.8 / 1.2 / 0.79 / 0.92 % in
    # periods 2-6; with it 0.51 % at period 4; every step within
    # the Picard tolerance 1e-4, median change 0.07 %, the largest at the phase where the DEM inflow
    # jumps), while the density's is 5e-4 and the period's mass imbalance 0.16 %: the Picard
    # tolerance's noise on the steep p_b(rho), not a drift. Checked: fem.solver.tolerance 3e-5 brings
    # the pressure's change to 2.6e-3 at period 4 (periodic at 5e-3) with the same record (gap density
    # 0.72201 against 0.72200, gap pressure 43.065 against 43.062 MPa), but 34 % more Picard maps per
    # step, 49 % more wall time, and 5 steps that miss the tighter tolerance within 40 maps.
    periodic_tolerance: 1.0e-2
  output: {vtk_every: 10}
