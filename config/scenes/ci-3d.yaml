# Scene `ci-3d`: the ci chain (its DEM, bridge and inlet) with the full 3-D FEM (freefem/fem/three_d)
# instead of plane strain. An overlay on the ci scene, used with it underneath:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/ci-3d.yaml --cores 2
# CI runs its FEM rules on the committed inlet fixture tests/fixtures/ci3d_inlet/inlet_velocity.txt
# (this scene's own regridded DEM feed; tests/fixtures/ci3d_inlet/README.md has the command that
# remakes it).
scene: ci-3d
fem:
  dimension: 3
  # the coarsest 3-D mesh, as uniform-feed-3d: 5 x 7 inlet nodes (1.5 cm x 1 cm), 2 wall layers + 8
  # graded roll-arc layers, 1200 tetrahedra, P2 velocity (6651 DOFs)
  mesh: {inlet_nx: 5, inlet_ny: 7, n_axial: 8, velocity_element_3d: P2}
  # spin-up CFL 1 and slip regularisation 1e-2 as uniform-feed-3d (that scene has the measurements).
  # spinup_step 8 s, not 2: the DEM feed's slow feed zone fills in pseudo-time capped by it; measured
  # on this scene's feed (2-core VM): 2 s -> 136 spin-up steps, 8 s -> 61, the same gap density
  # (0.7186) and gap pressure (41.9 MPa). The uniform tapered feed is slower with 8 s (122 steps
  # against 78), so it stays a scene choice. Measured with the solver as it is (wall-friction cap at
  # the mean stress, freefem/fem/three_d/forms.idp): 66 spin-up steps, 73 s,
  # gap density 0.71857 (2.0 % below the a-priori balance 0.7336), gap pressure 41.8 MPa, roll
  # force 12.95 kN.
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300, spinup_cfl: 1.0, spinup_step: 8.0}
  solver: {tolerance: 1.0e-4, max_iterations: 40, slip_regularization: 1.0e-2}
  output: {vtk_every: 1}
