# Scene `knobs-ci`: the knob ladder of the bridge on the ci DEM feed (run time against error,
# docs/knobs.md): the coarse-graining width D, the CG grid, the near-wall rule and the inlet coupling,
# all on one DEM run. Overlay on config/scenes/ci.yaml:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/knobs-ci.yaml --cores 2
scene: knobs-ci
sweep:
  table: config/sweeps/knobs-ci.tsv
  reference: ref
