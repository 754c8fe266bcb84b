# Scene `demo-3d`: the demo chain (its DEM, bridge and inlet) with the full 3-D FEM
# (freefem/compaction3d, issue #6) instead of plane strain. An overlay on the demo scene:
#   snakemake --configfile config/scenes/demo.yaml config/scenes/demo-3d.yaml --cores 2
scene: demo-3d
fem:
  dimension: 3
  # the middle level of the 3-D refinement study (bench/bench_fem3d_refinement.py --ratio 1.5):
  # 7 x 10 inlet nodes, 12 graded roll-arc layers, 4050 tetrahedra, P2 (20541 velocity DOFs)
  mesh: {inlet_nx: 7, inlet_ny: 10, n_axial: 12, velocity_element_3d: P2}
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300, spinup_cfl: 1.0, spinup_step: 8.0}
  solver: {tolerance: 1.0e-4, max_iterations: 40, slip_regularization: 1.0e-2}
  output: {vtk_every: 1}
