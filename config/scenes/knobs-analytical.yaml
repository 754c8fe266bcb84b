# Scene `knobs-analytical`: the knob ladder of the analytical scene (run time against error,
# docs/knobs.md). Overlay on config/scenes/analytical.yaml:
#   snakemake --configfile config/scenes/analytical.yaml config/scenes/knobs-analytical.yaml --cores 2
scene: knobs-analytical
sweep:
  table: config/sweeps/knobs-analytical.tsv
  reference: ref
