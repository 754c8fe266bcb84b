# Scene `knobs-demo`: the knob ladder of the demo scene (run time against error, docs/knobs.md).
# Overlay on config/scenes/demo.yaml:
#   snakemake --configfile config/scenes/demo.yaml config/scenes/knobs-demo.yaml --cores 2
scene: knobs-demo
sweep:
  table: config/sweeps/knobs-demo.tsv
  reference: ref
