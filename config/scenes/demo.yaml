# Scene `demo`: the default of `make demo`. DEM-fed 3-D FEM (freefem/fem/three_d), sized for about
# 8 minutes end to end on 2 cores. Plane strain on the same chain: overlay config/scenes/demo-2d.yaml.
scene: demo
feed:
  source: dem
compaction:
  model: fem
fem:
  dimension: 3
  # the coarsest 3-D mesh, as ci-3d: 5 x 7 inlet nodes, 2 wall layers + 8 graded roll-arc layers,
  # 1200 tetrahedra, P2 velocity (6651 DOFs). The 5 x 7 inlet samples the CG field coarsely; the
  # conservative transfer (regrid.transfer) gives it the CG's total flow in every phase.
  # Knob ladder (docs/knobs.md): this scene is the `demo` rung, 0.76 of the time of the reference
  # (2 x stiffer DEM, 12 layers); inflow 1.2 %, gap density 1.4 %, gap pressure 13 %, roll force 10 %
  # off it (the seed-to-seed floor: 0.16 %, 0.16 %, 1.7 %, 1.2 %).
  mesh: {inlet_nx: 5, inlet_ny: 7, n_axial: 8, velocity_element_3d: P2}
  # steady mode: the steady state under the period-mean DEM feed (a 3-D periodic record costs ~5 min
  # per screw period at this size: scene ci-3d-periodic). Spin-up settings as ci-3d.
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300, spinup_cfl: 1.0, spinup_step: 8.0}
  solver: {tolerance: 1.0e-4, max_iterations: 40, slip_regularization: 1.0e-2}
  output: {vtk_every: 1}

# ---- DEM. The ci particles (r_P = 2.0 mm, E = 8e6 Pa; see ci.yaml for why the barrel and gap are
# widened; gap 1.0 cm here) with a 4-pitch screw, 1.2 s of transient and 4 recorded turns (DEM to
# 6.25 s: steady by ~1.9 s, so the bridge records 3 whole turns from 2.5 s).
operation:
  roll_rpm: 40           # rpm, see geometry.rolls.gap below (the DEM rolls turn at it too)
geometry:
  screw: {length: 0.078}
  casing: {radius: 0.0223}
  # DECISION (FEM regime): the paper's 2 mm gap; the rolls at 40 rpm, the slowest measured speed at
  # which this DEM is steady within its 6.25 s. The coarse DEM delivers ~5x the paper's flow per
  # roll width (6.4e-6 m^3/s of solid at z1): the paper's 6 rpm would ask a gap density above 1, and
  # 23 rpm (asking 0.69) left the DEM unsteady by the steady-state rule (S up to 0.13 on z3 over the
  # last turn; the slower rolls draw the chamber down more slowly). At 40 rpm / 2 mm the a-priori
  # balance asks 0.40 (a loose ribbon; feed 0.028 of the roll surface speed).
  rolls: {gap: 0.002}
  hopper: {z_start: 0.004, length: 0.025, height: 0.045}
  mesh: {flight_segments_per_turn: 20}
dem:
  gap: 0.010
  particle: {radius_classes: 3}
  # E = 8e6 Pa, r_P = 2.0 mm. Pre-fill near the running packing: the screw channel packed at 0.9 r
  # (solid fraction 0.38; running ~0.41), overlaps relaxed in the first 0.02 s of loading
  # (workflow_scripts/dem/inputs.py prefill_particles; fractions in run.json). Measured (5 s runs,
  # steady-state rule, tol 0.10): fcc pre-fill never steady; non-overlapping helical pre-fill steady
  # at 2.12 s; this one at 1.63 s; channel 0.85 r + chamber 0.96 r at 1.72 s (the machine keeps
  # compacting slowly for seconds).
  knobs: {stiffness_scale: 8.0e-4, size_scale: 2.2222222222, prefill: true, prefill_channel_radius_scale: 0.9}
  timestep: 2.5e-5          # s, 0.18 x Rayleigh (r_min = 1.8 mm, E = 8e6 Pa)
  phases: {loading_time: 0.05, relax_time: 0.02, transient_time: 1.2, steady_turns: 4, loading_screw_fraction: 0.25}
  hopper_fill: {depth: 0.012, volume_fraction: 0.3, interval: 0.02}
  profile_every: 5
  restart_every: 50
  # typically 3 %; single contacts jam between flight and casing: a 6.25 s run reached 0.157 at 5.4 s
  # (one contact growing over 0.1 s, no lost particles), so demo allows 0.25 (a blow-up goes far beyond)
  guards: {max_overlap_ratio: 0.25}
# The DEM records 4 turns.
# Recording starts on the next whole T_S after the steady time (docs/method.md §3). The DEM records
# [1.25, 6.25] s; averaging 3 turns needs steady by 2.5 s. Measured with the rolls at 40 rpm (paper
# rules, tolerance 0.10): steady at 1.88 s, S <= 0.10 over the last hold, recording [2.5, 6.25] s.
# DECISION (mass-consistent inlet): the CG nodes cover the whole chamber section, cell-centred, with
# mirror particles at the walls, instead of the paper's Eq. 10 square a width D inside them: the Eq. 10
# square misses the wall band, whose FEM inlet nodes then take extrapolated values (measured on the ci
# DEM feed: CG flux through z1 0.990 of the DEM's plane throughput with Eq. 10, 1.004 with the full
# section; docs/inlet_coupling.md). 39 x 25 nodes over 6 cm: 1.5 x 2.4 mm < D = 5 mm.
coarse_graining: {grid: section, wall_correction: mirror, turns: 3}
