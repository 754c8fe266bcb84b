# Scene `ci`: the whole chain with the real LIGGGHTS and FreeFEM in minutes, for CI.
# Coarse, soft particles and a short screw; every deviation from the paper is a named knob.
# FEM: plane strain (fem.dimension 2); the same chain with the 3-D FEM is the ci-3d overlay.
scene: ci
feed:
  source: dem
compaction:
  model: fem
fem:
  dimension: 2
  # CI resolution: 11 inlet nodes (6 mm), 16 graded roll-arc segments, the mesh the FEM tests run
  # (1.6k velocity DOFs). Measured on this scene's DEM feed (2-core VM): 88 spin-up steps, 12 s (the
  # 21 x 24 mesh: 274 steps, 60 s); against 21 x 24 the gap density differs by 0.12 %, the gap
  # pressure by 4.4 %, the roll force by 1 % (bench/bench_fem2d_refinement.py has the uniform-feed
  # errors of each mesh).
  # Knob ladder (docs/knobs.md, uniform feed): this mesh is the mesh11x16 rung, 0.05 of the 31 x 36
  # reference's time; gap density 0.18 %, roll force 0.43 %, peak pressure 1.6 %, gap pressure 5.6 %
  # off it (the fastest rung within 5 % on all of these is 11 x 16 with CFL 1 and a 3e-3 steadiness test).
  mesh: {inlet_ny: 11, n_axial: 16}
  # steady: the steady state under the period-mean DEM feed. In physical time this feed becomes
  # periodic only at dt 0.0125 s, with one phase per period whose Picard iteration stalls near the
  # solver tolerance (docs/decisions.md, "Time loop of a periodic feed").
  # spinup_step 8 s and CFL 1 as ci-3d: the flux-coupled feed fills the slow feed zone in pseudo-time
  # capped by the step (measured on this feed: step 2 s and CFL 0.5 left a 0.23 % imbalance after
  # 400 steps; 8 s and CFL 1 settle in 374 steps at the balance's gap density to 0.15 %).
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 600, spinup_step: 8.0, spinup_cfl: 1.0}
  solver: {tolerance: 1.0e-4, max_iterations: 40}
  output: {vtk_every: 5}

# ---- DEM. Coarsened and softened so the whole DEM runs in about a minute of CPU.
# Short screw (3 pitches; the rear end moves, the tip stays at z1) and a small hopper.
# r = 2.0 mm particles (size_scale 2.22) no longer fit the 2 mm flight-casing clearance, so the
# barrel is widened to R_C = 2.23 cm (clearance 4.8 mm > d_max 4.4 mm, the paper's criterion), and
# the DEM gap is widened with the particles (about 2 d, as the paper's 0.36 cm for 0.18 cm).
operation:
  roll_rpm: 20           # rpm, see geometry.rolls.gap below (the DEM rolls turn at it too)
geometry:
  screw: {length: 0.06}
  casing: {radius: 0.0223}
  # DECISION (FEM regime): the paper's 2 mm gap, and the rolls as slow as the DEM's throughput allows.
  # The coarse DEM delivers ~5x the paper's flow per roll width (4.9e-6 m^3/s of solid at z1), so the
  # paper's 6 rpm would need a gap density above 1. At 17 rpm the balance asks 0.72 and the
  # plane-strain spin-up runs a gap cell to rho = 1; at 20 rpm it asks 0.61 and settles.
  rolls: {gap: 0.002}
  hopper: {z_start: 0.004, length: 0.02, height: 0.04}
  mesh: {flight_segments_per_turn: 20}
dem:
  gap: 0.009
  particle: {radius_classes: 3}
  knobs: {stiffness_scale: 8.0e-4, size_scale: 2.2222222222, prefill: true}   # E = 8e6 Pa, r_P = 2.0 mm
  timestep: 2.5e-5          # s, 0.18 x Rayleigh (r_min = 1.8 mm, E = 8e6 Pa); 400 steps per output
  phases: {loading_time: 0.05, transient_time: 0.35, steady_turns: 1, loading_screw_fraction: 0.25}
  hopper_fill: {depth: 0.012, volume_fraction: 0.3, interval: 0.02}
  profile_every: 2
  restart_every: 20
  guards: {max_overlap_ratio: 0.12}   # E = 8e6 Pa: max overlap/r_min typically 3 %, single-contact spikes to 8.5 %
# The record holds one screw turn.
# DECISION (mass-consistent inlet): the CG nodes cover the whole chamber section, cell-centred, with
# mirror particles at the walls, instead of the paper's Eq. 10 square a width D inside them: the Eq. 10
# square misses the wall band, whose FEM inlet nodes then take extrapolated values (measured on the ci
# DEM feed: CG flux through z1 0.990 of the DEM's plane throughput with Eq. 10, 1.004 with the full
# section; docs/inlet_coupling.md). 39 x 25 nodes over 6 cm: 1.5 x 2.4 mm < D = 5 mm.
coarse_graining: {grid: section, wall_correction: mirror, turns: 1}
# ---- Steady state. The ci DEM records one turn from t = 0.40 s and ends at 1.65 s, too short for
# the base rules (3-turn reference window, whole multiples of T_S). ci tests the plumbing, not the
# physics: a 1-turn reference window, half-turn centred smoothing, a quarter turn hold, t* = 0 at the
# DEM's recording start, and a 50 % band. A ci-like trial run had S up to 0.41 at 0.41 s (the
# chamber still filling: z0 delivers ~2x what z4 takes), so ci is NOT steady by the paper's
# criterion; demo and paper keep tolerance 0.10.
steady_state: {tolerance: 0.5, smoothing_turns: 0.5, reference_window_turns: 1, hold_turns: 0.25,
               phase_origin: dem_recording}
