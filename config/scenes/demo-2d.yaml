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
  # steps. Measured on the former demo point (rolls 40 rpm, gap 3 mm, velocity coupling; 2-core VM):
  # 157 spin-up steps, mass in = out to 0.49 %, gap density 0.5306 against the balance's 0.5332.
  # KNOWN FAILURE on the flux-coupled feed at 2 mm (FEM/DEM solid flow 0.996; the balance asks
  # 0.3987): after the 300 spin-up steps the gap density is 0.39796 (-0.2 %) at 4.14 MPa, but mass
  # out / in is 1.0064 (tolerance 0.5 %) and the Picard residual 9.1e-4 after 40 maps (tolerance
  # 1e-4), so fem_solve refuses the result. A larger Picard budget does not help: with
  # fem.solver.max_iterations 80 the residual at spin-up step 154 is 9.7e-4 (7.2e-4 with 40); a
  # longer spin-up is untested.
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300, spinup_tolerance: 0.005, spinup_cfl: 0.5, spinup_step: 2.0}
  solver: {tolerance: 1.0e-4, max_iterations: 40, slip_regularization: 1.0e-3}
