# Scene `uniform-feed-3d`: uniform axial inlet velocity, no DEM (stages 1-4 skipped), full 3-D FEM
# (freefem/fem/three_d) on a coarse mesh, for users and the 3-D benchmarks.
# The default machine: side walls tapering from the 6 cm chamber at z1 to the 3.8 cm rolls and
# cheek plates at z2, frictionless chamber walls (fem.friction_chamber, Mazor §2.4). It converges
# with the associated cap flow (freefem/common/barotropic_cap.idp; the corner-only rule jams the
# taper): measured 40 spin-up steps, 44 s on the 2-core VM, mass in = out to 0.1 %, rho_gap 0.9 %
# below the balance, mirror-symmetric to 1e-10 (tests/test_fem3d_uniform.py).
scene: uniform-feed-3d
feed:
  source: uniform
  # m/s. 3-D mass balance (docs/method.md §6): rho_gap = rho_in U w^2 / (omega R g w_R); with w = 6 cm
  # and w_R = 3.8 cm, U = 1.27 mm/s gives rho_gap = 0.574, the plane-strain uniform-feed scene's value.
  uniform_velocity: 0.00127
compaction:
  model: fem
fem:
  dimension: 3
  # Coarse: 5 x 7 inlet nodes (1.5 cm x 1 cm), 2 wall layers + 8 graded roll-arc layers, 1200
  # tetrahedra, P2 velocity (6.7k DOFs). Odd node counts keep the mesh mirror-symmetric in x and y.
  # Knob ladder (docs/knobs.md, knobs-uniform-3d): this mesh is the `mesh5x7x8` rung, 0.35 of the
  # time of 7 x 9 x 12; gap density 0.11 %, gap pressure 11 %, roll force 2.9 % off it.
  mesh: {inlet_nx: 5, inlet_ny: 7, n_axial: 8, velocity_element_3d: P2}
  # spin-up CFL 1 (not the base 0.5, a plane-strain decision): with P2 here, CFL 0.5 / steps <= 0.5 s
  # let the gap density overshoot to 0.94 until a gap cell reached rho = 1 (step 13).
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300, spinup_cfl: 1.0}
  # slip regularisation 1e-2 of the roll speed, not the base 1e-3 (a plane-strain decision, where the
  # nip angle needed it): measured on the straight chamber (frictionless walls), 1e-3 let the spin-up
  # overshoot until a gap cell reached rho = 1 (step 12), 1e-2 converges in 26 steps; on the tapered
  # chamber 1e-3 took 155 steps against 74 and broke the mirror symmetry to 3e-6 (1e-2: 2e-11).
  solver: {tolerance: 1.0e-4, max_iterations: 40, slip_regularization: 1.0e-2}
  output: {vtk_every: 1}
