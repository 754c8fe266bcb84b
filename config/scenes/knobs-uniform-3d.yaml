# Scene `knobs-uniform-3d`: the knob ladder of the tapered 3-D FEM on a uniform feed (run time
# against error, docs/knobs.md). Overlay on config/scenes/uniform-feed-3d.yaml:
#   snakemake --configfile config/scenes/uniform-feed-3d.yaml config/scenes/knobs-uniform-3d.yaml --cores 2
scene: knobs-uniform-3d
sweep:
  table: config/sweeps/knobs-uniform-3d.tsv
  reference: ref
