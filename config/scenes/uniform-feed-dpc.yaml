# Scene `uniform-feed-dpc`: the uniform feed of the `uniform-feed` scene (plane strain, no DEM),
# compacted by the elastoplastic density-dependent DPC (fem.model dpc) instead of the barotropic
# cap flow:
#   snakemake --configfile config/scenes/uniform-feed-dpc.yaml --cores 2
# The domain is the region between the rolls from the inlet face at the feed's fill angle
# (config.yaml, fem.dpc), fed with the uniform feed's flux. docs/decisions.md ("Elastoplastic DPC
# in the roll FEM") has the refinement study behind the mesh; johanson_crosscheck compares it with
# rolling theory.
scene: uniform-feed-dpc
feed:
  source: uniform
  uniform_velocity: 0.002   # m/s over the 6 cm chamber section: rho_gap = 0.573 by the a-priori balance
compaction:
  model: fem
fem:
  dimension: 2
  model: dpc
  # the CI mesh (11 inlet nodes, 16 graded roll-arc segments), each cell four triangles: the
  # criss-cross pattern's gap pressure converges with order 2.2, the union jack's alternates with
  # the parity of the roll-arc segments (docs/decisions.md); ~65 s on the 2-core VM
  mesh: {inlet_ny: 11, n_axial: 16, pattern: criss_cross}
  # the steady state is the answer; the nip starts at the feed density (no prefill), so the gap
  # density comes from the flow itself
  time: {mode: steady, screw_periods: 1, prefill_nip: false}
