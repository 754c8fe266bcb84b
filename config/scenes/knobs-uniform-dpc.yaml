# Scene `knobs-uniform-dpc`: the knob ladder of the uniform-feed-dpc scene (the elastoplastic model,
# plane strain, steady; run time against error, docs/knobs.md). Overlay on
# config/scenes/uniform-feed-dpc.yaml:
#   snakemake --configfile config/scenes/uniform-feed-dpc.yaml config/scenes/knobs-uniform-dpc.yaml --cores 2
scene: knobs-uniform-dpc
sweep:
  table: config/sweeps/knobs-uniform-dpc.tsv
  reference: ref
