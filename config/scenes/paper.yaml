# Scene `paper`: Mazor et al. 2018 Tables 1-3 as published (cluster-sized; not run here).
# The base config already holds the paper's values; this overlay pins the ones that scenes
# commonly change, so the paper scene stays the paper whatever the base file becomes.
# Deviation (documented in config.yaml): dem.timestep is 0.2 x the Rayleigh step, not Table 2's
# 5e-6 s, which exceeds the Rayleigh limit of Table 2's own particles.
# Cluster request (docs/cluster.md section 5): 30 s simulated (10 loading + 13.75 transient + 5 turns
# x 1.25 s) at dt 2.5e-7 s = 1.2e8 steps x ~8e4 particles = ~1e13 atom-steps; at the 2.0e6
# atom-steps/s per core measured with 1e4 particles that is 1330 core-hours at perfect scaling.
# Request for dem_run (profiles/slurm): 32 MPI ranks (tasks: 32, cpus_per_task: 1), 16 GB, runtime
# 48 h with retries 3 (each retry resumes from the newest restart): ~3 days, ~2300 core-hours at an
# assumed 60 % parallel efficiency (measured: 83 % on 2 ranks at 5000 particles per rank).
# fem_solve (3-D, ~1.2e6 velocity DOFs, sequential FreeFEM): 1 core, 64 GB, 7 days, extrapolated
# from the 3-D refinement ladder; bridge rules 1 core, 16 GB, 4 h.
scene: paper
feed:
  source: dem
compaction:
  model: fem
operation:
  screw_rpm: 48
  roll_rpm: 6
dem:
  gap: 0.0036
  particle: {radius: 0.0009, radius_spread: 0.10, youngs_modulus: 1.0e+10}
  knobs: {stiffness_scale: 1.0, size_scale: 1.0, prefill: false}
  phases: {loading_time: 10.0, transient_time: 13.75, steady_turns: 5}
coarse_graining: {nx: 39, ny: 25, side: 0.05, width_over_radius: 2.5, turns: 5}
# Mazor §3: V_steady(z) is the mean "along 10 s of steady state" = 8 turns, here [20, 30] s.
steady_state: {reference_window_turns: 8, phase_origin: absolute}
fem:
  dimension: 3
  mesh: {inlet_nx: 20, inlet_ny: 61}
