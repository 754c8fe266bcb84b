# Scene `uniform-feed-dpc3d`: the uniform feed of `uniform-feed-3d` (no DEM) compacted by the
# elastoplastic density-dependent DPC (fem.model dpc) in 3-D: the region between the rolls from the
# face at the feed's fill angle (12.5 deg for this feed), across the roll width between the two
# cheek plates (Coulomb 0.4 on rolls and cheek plates, the normal pressure from the contact
# multipliers, no cap).
#   snakemake --configfile config/scenes/uniform-feed-dpc3d.yaml --cores 2
# docs/decisions.md ("Elastoplastic DPC in 3-D") has the measurements behind the mesh.
scene: uniform-feed-dpc3d
feed:
  source: uniform
  # m/s over the 6 cm chamber section: the plane-strain uniform-feed-dpc flux per width over the
  # 3.8 cm roll width (rho_gap 0.573 by the a-priori balance)
  uniform_velocity: 0.00127
compaction:
  model: fem
fem:
  dimension: 3
  model: dpc
  # the plane-strain section of the CI tests (9 inlet nodes across the gap, 12 graded roll-arc
  # segments) and 5 vertices across the width (4 cells of 9.5 mm)
  mesh: {inlet_nx: 5, inlet_ny: 9, n_axial: 12}
  dpc: {carry_order: 1}   # (the 3-D case carries to first order)
  # the steady state is the answer; the nip starts at the feed density (no prefill)
  time: {mode: steady, screw_periods: 1, prefill_nip: false}
