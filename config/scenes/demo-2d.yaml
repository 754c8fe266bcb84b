# Scene `demo-2d`: the demo chain (its DEM, bridge and feed) with the plane-strain FEM
# (freefem/fem/plane_strain) instead of 3-D. An overlay on the demo scene:
#   snakemake --configfile config/scenes/demo.yaml config/scenes/demo-2d.yaml --cores 2
# (its own results/demo-2d folder, so the DEM runs again there).
scene: demo-2d
fem:
  dimension: 2
  # 21 x 24 (4.8k velocity DOFs; the 3-D feed is integrated across x on 20 inlet columns, the base
  # value), the spin-up settings of the plane-strain solver (config.yaml)
  mesh: {inlet_nx: 20, inlet_ny: 21, n_axial: 24}
  # spin-up tolerance 0.005 (base 1e-3): on the demo feeds one cell keeps oscillating at 21 x 24
  # (max|drho/dt| g / (omega R) ~0.01, a local limit cycle), so the base test may not pass in 300
  # steps. Measured on the former demo point (rolls 40 rpm, gap 3 mm, velocity coupling; 2-core VM;
  # to be remeasured on the flux-coupled feed at 2 mm, which asks 0.40):
  # 157 spin-up steps, mass in = out to 0.49 %, gap density 0.5306 against the balance's 0.5332
  # (the 3-D demo: 0.5529 / 0.5520 on its coarser 5 x 7 inlet, whose inflow is 3.5 % higher).
  # End to end through Snakemake: ~7 min (DEM ~6 min, FEM 42-73 s), with the same CG average as
  # the demo scene's DEM, byte for byte (same config and seeds).
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300, spinup_tolerance: 0.005, spinup_cfl: 0.5, spinup_step: 2.0}
  solver: {tolerance: 1.0e-4, max_iterations: 40, slip_regularization: 1.0e-3}
