# Scene `uniform-feed-3d`: uniform axial inlet velocity, no DEM (stages 1-4 skipped), full 3-D FEM
# (freefem/compaction3d, issue #6) on a coarse mesh, for users and the 3-D benchmarks.
#
# DECISION (until issue #6's tapered chamber converges): the rolls and cheek plates are as wide as
# the chamber (geometry.rolls.width = chamber side 6 cm), i.e. a straight chamber without the
# side-wall taper. With the README's taper (6 cm -> 3.8 cm from z1 to z2) the spin-up fails at
# step ~31: a first-layer cell at the tapered wall's inlet edge compacts to rho = 1 (measured,
# also without wall friction and with smaller steps). The straight chamber converges (27 spin-up
# steps, ~90 s on a loaded 2-core VM, mass in = out to 0.05 %, rho_gap within 0.4 % of the balance).
scene: uniform-feed-3d
feed:
  source: uniform
  # m/s. 3-D mass balance (DESIGN §6): rho_gap = rho_in U w^2 / (omega R g w_R); with w_R = w = 6 cm
  # U = 2 mm/s gives rho_gap = 0.573, the plane-strain uniform-feed scene's gap density.
  uniform_velocity: 0.002
geometry:
  rolls: {width: 0.06}
compaction:
  model: fem
fem:
  dimension: 3
  # Coarse: 5 x 7 inlet nodes (1.5 cm x 1 cm), 2 wall layers + 8 graded roll-arc layers, 1200
  # tetrahedra, P2 velocity (6.7k DOFs). Odd node counts keep the mesh mirror-symmetric in x and y.
  mesh: {inlet_nx: 5, inlet_ny: 7, n_axial: 8, velocity_element_3d: P2}
  # spin-up CFL 1 (not the base 0.5, a plane-strain decision): with P2 here, CFL 0.5 / steps <= 0.5 s
  # let the gap density overshoot to 0.94 until a gap cell reached rho = 1 (step 13).
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300, spinup_cfl: 1.0}
  solver: {tolerance: 1.0e-4, max_iterations: 40}
  output: {vtk_every: 1}
