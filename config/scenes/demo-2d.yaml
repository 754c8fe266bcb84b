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
  # DECISION (flux-coupled feed at 2 mm, FEM/DEM solid flow 0.996, the balance asks 0.3987): the
  # Coulomb regularisation of the 3-D demo (slip_regularization 0.01, base 1e-3) and up to 600
  # spin-up steps. Measured (2-core VM, under load):
  #  - base 1e-3: after 300 steps mass out / in 1.0064 and the Picard iteration stalls at residual
  #    4e-4 ... 1e-3 in 40 maps (80 maps: 9.7e-4), so fem_solve refused it; 1e-3 with the ci
  #    scene's spin-up steps (cfl 1, 8 s) stalls the same way and drains more slowly;
  #  - 0.01: every Picard solve converges (<= 31 maps); the domain drains its initial excess
  #    slowly (mass out / in 1.011 at step 200, 1.0056 at 320) and the spin-up ends at step 349:
  #    gap density 0.39744 (-0.3 %), gap pressure 4.14 MPa, roll force 27.8 kN/m, 460 s;
  #  - on the same pseudo-time path the two regularisations differ by 0.3-0.5 % in gap pressure and
  #    < 0.05 % in gap density (steps 100-160).
  # The feed zone of this starved point (feed 0.044 of the roll speed) dilates to a near void
  # (domain density down to 0.001 at the inlet corners; summary.json domain_density_min).
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 600, spinup_tolerance: 0.005, spinup_cfl: 0.5, spinup_step: 2.0}
  solver: {tolerance: 1.0e-4, max_iterations: 40, slip_regularization: 1.0e-2}
