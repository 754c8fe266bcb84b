# Scene `demo`: the README default. DEM-fed FEM, sized for <= 15 min on 2 cores.
# FEM: plane strain (fem.dimension 2) until the 3-D solver lands (issue #6).
scene: demo
feed:
  source: dem
compaction:
  model: fem
fem:
  dimension: 2
  # 21 x 24 (4.8k velocity DOFs; ci runs the 11 x 16 CI mesh) in steady mode: the period-mean DEM
  # feed (a recorded physical-time run first settles for ~1000 steps, and the dilated feed zone
  # absorbs most of the screw's pulsation; README status, issue #6).
  mesh: {inlet_ny: 21, n_axial: 24}
  # spin-up tolerance 0.005 (base 1e-3), measured on this scene's DEM feed (gap 3.5 mm, 30 rpm): one
  # cell keeps oscillating (max|drho/dt| g / (omega R) ~0.01 at 21 x 24, a local limit cycle), so the
  # base test may not pass in 300 steps. With 0.005 (2026-12-13, loaded VM) the spin-up ends at step
  # 225 (205 s, 19 Picard maps per step): mass in = out to 0.11 %, gap density 0.638 against the
  # balance's 0.644. (0.02 stopped at 1.25 % imbalance, above fem.time.record_mass_tolerance, which
  # steady mode now refuses in the config check.)
  # Re-measured with the symmetric L D L^T momentum solve (session 4, loaded VM): 91 spin-up steps,
  # 92 s, the same state (gap density 0.6376, gap pressure 24.0 MPa, roll force 217 kN/m).
  time: {mode: steady, screw_periods: 1, spinup_max_steps: 300, spinup_tolerance: 0.005}
  solver: {tolerance: 1.0e-4, max_iterations: 40}

# ---- DEM (owner: DEM stage). The ci particles (r_P = 2.0 mm, E = 8e6 Pa; see ci.yaml for why the
# barrel and gap are widened; gap 1.0 cm here) with a 4-pitch screw, 1.2 s of transient and 4
# recorded turns (DEM to 6.25 s: steady by ~1.7 s, so the bridge records 3 whole turns from 2.5 s).
operation:
  roll_rpm: 30           # rpm, see geometry.rolls.gap below (the DEM rolls turn at it too)
geometry:
  screw: {length: 0.078}
  casing: {radius: 0.0223}
  # DECISION (FEM regime): the coarse DEM delivers ~5x the paper's flow per roll width, and more with
  # faster rolls (demo at 30 rpm: 1.18e-3 m^2/s per roll width, against 7.0e-4 at 6 rpm: the rolls
  # draw from the chamber). At the 10 mm DEM gap with 6 rpm rolls the FEM did not converge (issue #9);
  # at 3.5 mm and 30 rpm the a-priori balance asks rho_gap 0.64 and the spin-up settles (see
  # fem.time.spinup_tolerance above).
  rolls: {gap: 0.0035}
  hopper: {z_start: 0.004, length: 0.025, height: 0.045}
  mesh: {flight_segments_per_turn: 20}
dem:
  gap: 0.010
  particle: {radius_classes: 3}
  # E = 8e6 Pa, r_P = 2.0 mm. Pre-fill near the running packing: the screw channel packed at 0.9 r
  # (solid fraction 0.38; running ~0.41), overlaps relaxed in the first 0.02 s of loading
  # (dem_input.prefill_particles; fractions in run.json). Measured (5 s runs, bridge rule, tol 0.10):
  # fcc pre-fill never steady; non-overlapping helical pre-fill steady at 2.12 s; this one at 1.63 s;
  # channel 0.85 r + chamber 0.96 r at 1.72 s (the machine keeps compacting slowly for seconds).
  knobs: {stiffness_scale: 8.0e-4, size_scale: 2.2222222222, prefill: true, prefill_channel_radius_scale: 0.9}
  timestep: 2.5e-5          # s, 0.18 x Rayleigh (r_min = 1.8 mm, E = 8e6 Pa)
  phases: {loading_time: 0.05, relax_time: 0.02, transient_time: 1.2, steady_turns: 4, loading_screw_fraction: 0.25}
  hopper_fill: {depth: 0.012, volume_fraction: 0.3, interval: 0.02}
  profile_every: 5
  restart_every: 50
  # typically 3 %; single contacts jam between flight and casing: a 6.25 s run reached 0.157 at 5.4 s
  # (one contact growing over 0.1 s, no lost particles), so demo allows 0.25 (a blow-up goes far beyond)
  guards: {max_overlap_ratio: 0.25}
# Eq. 10 with D = 5 mm and r_max = 2.2 mm needs l < 4.56 cm; the DEM records 4 turns.
# (Set by the DEM stage for these particles; CG owner to review.)
# Bridge review: recording starts on the next whole T_S after the steady time (DESIGN §3). The DEM
# records [1.25, 6.25] s; averaging 3 turns needs steady by 2.5 s. DEM stage, measured (2026-12-13,
# paper rules, tolerance 0.10): steady at 2.11 s, recording [2.5, 6.25] s, S <= 0.09 over the last hold.
coarse_graining: {side: 0.045, turns: 3}
