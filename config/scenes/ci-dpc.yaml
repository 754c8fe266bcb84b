# Scene `ci-dpc`: the ci chain (coarse DEM feed, plane strain) with the elastoplastic DPC
# (fem.model dpc) in physical time: the screw-period variation of the DEM feed through the nip.
# Use it with the ci scene underneath:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/ci-dpc.yaml --cores 2
# The domain is the region between the rolls from the inlet face at the feed's fill angle
# (config.yaml, fem.dpc), fed with the DEM's flux of each time step. docs/decisions.md
# ("Elastoplastic DPC in the roll FEM", "Physical time") has the step study behind the step.
scene: ci-dpc
fem:
  dimension: 2   # (as ci's; the elastoplastic model is plane strain)
  model: dpc
  # the ci mesh as union jack (two triangles per cell, a third of the criss-cross time per step)
  mesh: {pattern: union_jack}
  # 1 ms: roll speed x step / gap cell = 0.52 at the ci scene's 20 rpm (fem.dpc.max_gap_courant
  # allows 4; at 2.6 the DEM feed's phases left Newton unconverged after 40 iterations, and the
  # roll force carries a first-order step error that is 0.4 % at Courant 0.5 on the uniform feed)
  time: {mode: periodic, step: 0.001, screw_periods: 2}   # two recorded periods: the ribbon stage resolves the period
  output: {vtk_every: 250}
