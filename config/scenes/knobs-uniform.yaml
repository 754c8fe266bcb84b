# Scene `knobs-uniform`: the knob ladder of the uniform-feed scene (run time against error,
# docs/knobs.md). Overlay on config/scenes/uniform-feed.yaml:
#   snakemake --configfile config/scenes/uniform-feed.yaml config/scenes/knobs-uniform.yaml --cores 2
scene: knobs-uniform
fem:
  time: {spinup_max_steps: 600}
sweep:
  table: config/sweeps/knobs-uniform.tsv
  reference: ref
