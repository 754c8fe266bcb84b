# Scene `ci-screw-sweep`: the ci chain at two screw speeds (config/sweeps/ci-screw-speed.tsv),
# one Snakemake invocation; each speed needs its own DEM, the DEM machine geometry is shared.
# Use it with the ci scene underneath:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/ci-screw-sweep.yaml --cores 2
scene: ci-screw-sweep
sweep:
  table: config/sweeps/ci-screw-speed.tsv
