# Scene `ci-screw-sweep`: the ci chain at two screw speeds (config/sweeps/ci-screw-speed.tsv),
# one Snakemake invocation; each speed needs its own DEM, the geometry is shared.
# Use it with the ci scene underneath:
#   snakemake --configfile config/scenes/ci.yaml config/scenes/ci-screw-sweep.yaml --cores 2
scene: ci-screw-sweep
sweep:
  table: config/sweeps/ci-screw-speed.tsv
# The slower screw fills the ci chamber more slowly: at 40 rpm the ci DEM (0.35 s of transient) was
# steady only at 0.44 s, after its recording had started (bridge refusal, measured 2026-12-13), so
# the sweep's DEMs run 0.15 s more transient at both speeds.
dem:
  phases: {transient_time: 0.5}
