# Scene `ci-3d`: the ci chain (its DEM, bridge and inlet) with the full 3-D FEM (freefem/compaction3d,
# issue #6) instead of plane strain. An overlay on the ci scene, used with it underneath:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/ci-3d.yaml --cores 2
# CI runs its FEM stage on the committed inlet fixture tests/fixtures/ci3d_inlet_velocity.txt (this
# scene's own regridded DEM feed; tests/fixtures/README.md has the command that remakes it).
scene: ci-3d
fem:
  dimension: 3
  # the coarsest 3-D mesh, as uniform-feed-3d: 5 x 7 inlet nodes (1.5 cm x 1 cm), 2 wall layers + 8
  # graded roll-arc layers, 1200 tetrahedra, P2 velocity (6651 DOFs)
  mesh: {inlet_nx: 5, inlet_ny: 7, n_axial: 8, velocity_element_3d: P2}
  # spin-up CFL 1 and slip regularisation 1e-2 as uniform-feed-3d (that scene has the measurements).
  # spinup_step 8 s, not 2: the DEM feed's slow feed zone fills in pseudo-time capped by it; measured
  # on this scene's feed (loaded 2-core VM): 2 s -> 136 spin-up steps, 846 linear solves, 194 s;
  # 8 s -> 61 steps (with the frozen-matrix Picard and the far-tolerance, config/config.yaml):
  # the same gap density (0.7186) and gap pressure (41.9 MPa). The uniform tapered feed is slower
  # with 8 s (122 steps against 78), so it stays a scene choice. With the cheek-plate friction cap
  # (freefem/compaction3d/forms.idp): 46 steps, 56 s beside another FreeFEM run; with the cap at the
  # mean stress (session 7): 66 steps, 73 s beside two other runs, gap density 0.71857 (0.71875).
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300, spinup_cfl: 1.0, spinup_step: 8.0}
  solver: {tolerance: 1.0e-4, max_iterations: 40, slip_regularization: 1.0e-2}
  output: {vtk_every: 1}
