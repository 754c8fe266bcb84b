# rollsim base configuration: Komarek B050H roll press fed by a single screw, MCC Avicel PH101.
#
# SI units everywhere (m, kg, s, Pa, rad); comments give the value in the paper's units and its
# source. "Mazor" = Mazor et al., Powder Technology 337 (2018); "§N" = docs/method.md §N.
# Every key, its unit and its meaning: config/README.md; the reasons behind DECISION notes:
# docs/decisions.md.
# A scene (config/scenes/<name>.yaml) is an overlay merged on top of this file by
#   snakemake --configfile config/scenes/<name>.yaml --cores N
# Every key is checked against config/schema.yaml and the cross-field rules in
# workflow_scripts/common/validation.py before any job starts.

scene: default            # results go to results/<scene>/
case: null                # set per case by a sweep (results/<scene>/<case>/); null outside sweeps
sweep:
  table: null             # sweep table (TSV/CSV: a 'case' column + dotted-key columns); null = single run
  reference: null         # knob ladder: the case the others are measured against (docs/knobs.md); null = plain sweep
seed: 15485863            # master seed (prime > 10000, a LIGGGHTS requirement); derived seeds are recorded

# ----------------------------------------------------------------------------------------------
# Which stages run (docs/method.md §8). feed.source decides whether the DEM chain (stages 1-4) runs;
# compaction.model decides whether the FEM runs or the analytical rolling theory answers instead.
feed:
  source: dem             # dem | uniform | analytic | file
  uniform_velocity: 0.01  # m/s, axial inlet velocity for source=uniform (Mazor Fig. 8: 0.5-1.5 cm/s)
  analytic:               # screw-like rotating profile for source=analytic (docs/method.md §8)
    mean_velocity: 0.01   # m/s, mean axial velocity over the inlet
    amplitude: 0.5        # -, relative amplitude of the rotating lobe (0 = uniform)
  file: null              # path to an inlet-velocity file in the regrid format, for source=file

compaction:
  model: fem              # fem | johanson  (johanson = analytical scene, no FEM)

# ----------------------------------------------------------------------------------------------
# Geometry (docs/method.md §1; Mazor Table 1 and Table 3). Frame: screw axis = z (flow towards +z),
# roll axes parallel to x, rolls stacked in y, gap centred on y = 0, gravity along -y.
geometry:
  screw:
    length: 0.15            # m, l_s = 15 cm (Table 1); the screw ends at the tip z = stations.z1
    pitch: 0.0195           # m, l_p = 1.95 cm (Table 1)
    flight_thickness: 0.005 # m, t_sf = 0.5 cm (Table 1)
    flight_diameter: 0.035  # m, d_sf = 3.5 cm (Table 1)
    shaft_diameter: 0.019   # m, d_ss = 1.9 cm (Table 1)
    handedness: right       # right | left: sense of the helix; with rotation.sense it sets the conveying direction
  casing:
    # Table 1 gives d_c = 3.8 cm, the text (Mazor §3.1) R_C = 1.95 cm and a 0.2 cm flight-casing
    # clearance. DECISION: R_C = 1.95 cm, so the 0.2 cm clearance the particles need is kept.
    radius: 0.0195          # m
  hopper:
    # Not dimensioned in Mazor; DECISION: a vertical box over the rear of the barrel.
    z_start: 0.005          # m, hopper opening starts this far downstream of the screw's rear end
    length: 0.05            # m, axial length of the opening
    half_width: 0.017       # m, half width (x) of the opening (< casing radius)
    height: 0.06            # m, hopper wall height above the barrel axis
  chamber:
    # Square section of side w = 6 cm from z1 to the rolls (Mazor §3.1). DECISION (the paper does
    # not say how 6 cm meets the 3.8 cm roll width): the side walls (x) taper linearly from
    # +-w/2 at z1 to the cheek plates +-w_R/2 at z2; the top/bottom walls stay at y = +-w/2 to z2.
    side: 0.06              # m, w
  rolls:
    diameter: 0.10          # m, d_R = 10 cm (Table 1)
    width: 0.038            # m, w_R = 3.8 cm (Table 1); cheek plates at x = +-w_R/2
    gap: 0.002              # m, d_min = 0.2 cm (Table 1): the FEM gap (DEM gap: dem.gap)
    center_z: 0.21          # m, z4 = 21 cm (Table 3): roll centres (narrowest gap)
    cheek_extent: 0.01      # m, cheek plates reach this far past the narrowest gap
  stations:                 # m, axial planes for throughput (Table 3)
    z0: 0.12                # inside the screw barrel
    z1: 0.15                # screw tip = compaction-region inlet = DEM->FEM interface
    z2: 0.165               # rolls meet the chamber walls (checked against the generated geometry)
    z3: 0.1875              # mid point between z2 and z4
    z4: 0.21                # narrowest gap
  mesh:
    segments_per_turn: 36   # facets per 2*pi around the screw axis (shaft, casing, end-plate hole); a fidelity knob
    flight_segments_per_turn: 36  # facets per turn of the helical flight (docs/method.md §10: 20 saves DEM time); a fidelity knob
    roll_segments_per_turn: 72    # facets per 2*pi around each roll (vertex at the nip, so the faceted gap is exact); a fidelity knob
    axial_segment: 0.005    # m, facet length along straight walls
    z2_tolerance: 0.002     # m, allowed |z2(generated) - stations.z2|

# ----------------------------------------------------------------------------------------------
# Operation (Mazor §2.2 and Table 2).
operation:
  screw_rpm: 48             # rpm (T_S = 1.25 s)
  roll_rpm: 6               # rpm (omega = 0.628 rad/s; Mazor uses 0.63 rad/s)

# ----------------------------------------------------------------------------------------------
# DEM feeder (docs/method.md §2; Mazor Table 2). Knobs that soften or coarsen are named and default to 1.
dem:
  gap: 0.0036               # m, DEM gap 0.36 cm (Table 2), wider than the FEM's so rigid particles flow
  particle:
    density: 1560.0         # kg/m^3 (Table 2: 1.56 g/cm^3)
    radius: 0.0009          # m, mean radius r_P = 0.09 cm (Table 2)
    radius_spread: 0.10     # -, uniform in r_P*(1 +- spread) (Mazor §2.3.1)
    radius_classes: 5       # -, equally likely, evenly spaced radii discretising the uniform distribution (LIGGGHTS templates have one radius each)
    youngs_modulus: 1.0e+10 # Pa (Table 2)
    poisson_ratio: 0.30     # - (Table 2)
  wall:
    youngs_modulus: 1.8e+11 # Pa, steel (Table 2)
    poisson_ratio: 0.30     # - (Table 2)
  restitution: {particle_particle: 0.83, particle_wall: 0.80}      # - (Table 2)
  friction: {particle_particle: 0.53, particle_wall: 0.20}         # -, sliding (Table 2)
  rolling_friction: {particle_particle: 0.25, particle_wall: 0.10} # - (Table 2)
  rolling_model: epsd2      # cdt | epsd | epsd2 (LIGGGHTS rolling_friction model)
  # s. Table 2 gives 5.0e-6 s, but that is 2.9 x the Rayleigh time step of Table 2's own particles
  # (dt_R = 1.75e-6 s for r_min = 0.81 mm, E = 1e10 Pa), and the config check refuses dt above the
  # Rayleigh limit (docs/method.md §2). DECISION: 2.5e-7 s (<= 0.2 dt_R, an integer divisor of the 0.01 s output).
  timestep: 2.5e-7
  output_interval: 0.01     # s, Delta t (Table 2)
  # Hopper feed. Mazor §2.3.2 inserts 7500 particles/s into a box in the hopper to keep it full.
  # DECISION: insert/pack tops the box up to a volume fraction every `interval`, so insertion
  # keeps pace with the screw whatever its delivery (the hopper stays full, never overflows).
  hopper_fill:
    depth: 0.01             # m, insertion box: the top `depth` of the hopper (x, z: the opening less r_max)
    volume_fraction: 0.35   # -, solid fraction the insertion box is topped up to
    interval: 0.05          # s, top-up period
  profile_every: 5          # output intervals between `profile/` snapshots (z0-D-r_max .. z2+D+r_max; Mazor Figs. 9-10)
  restart_every: 50         # output intervals between restart files (a killed run resumes from the latest)
  # -, LIGGGHTS neighbour skin / r_max. DECISION: 0.4, not 1.0: the ci DEM to 0.5 s takes 22.0 s CPU
  # against 27.6 s (-20 %), same counts; only neighbour bookkeeping changes, not the contact model.
  neighbor_skin_ratio: 0.4
  mpi_processes: 1          # LIGGGHTS processes (mpirun -np); the rule's threads. docs/method.md §10: np 2 is slower for small runs
  knobs:
    stiffness_scale: 1.0    # -, E_particle and E_wall multiplied by this (softening; docs/method.md §2)
    size_scale: 1.0         # -, particle radius multiplied by this (coarsening; docs/method.md §2)
    prefill: false          # fill screw channel and chamber from a lattice instead of literal loading
    # -, the screw-channel pre-fill is packed as if the particles had this fraction of their radius
    # (< 1: denser than a non-overlapping lattice allows, overlaps up to (1 - scale)(r_i + r_j), removed
    # by the relaxation at the start of loading, dem.phases.relax_time). DECISION: a running screw
    # channel holds solid fraction ~0.41, a non-overlapping lattice ~0.30 (3 rings x 3 rows per channel
    # section); 0.9 gives ~0.38. The chamber is packed without overlap (~0.36, close to its running count).
    prefill_channel_radius_scale: 1.0
    prefill_chamber_radius_scale: 1.0   # -, the same for the chamber pre-fill (z1 .. z4)
  phases:
    loading_time: 10.0      # s, hopper filling, gap closed (Mazor: transient from t = 10 s)
    # s, first part of loading integrated with a displacement cap (fix nve/limit, 0.002 r_min per step)
    # and viscous damping, so an overlapping pre-fill relaxes without blowing up; a multiple of the
    # output interval, <= loading_time; 0 = none. The overlap guard starts after it.
    relax_time: 0.0
    loading_screw_fraction: 0.25  # -, screw speed during loading as a fraction of operation.screw_rpm
    transient_time: 13.75   # s, operational speeds before recording may start (Mazor: recording from 23.75 s)
    steady_turns: 5         # screw turns recorded in the steady phase (Mazor §3)
  guards:
    max_lost_fraction: 0.001   # -, lost particles / inserted before the run fails
    max_overlap_ratio: 0.05    # -, max overlap / radius before the run fails
    rayleigh_fraction: 0.2     # -, dt must be below this fraction of the Rayleigh time step

# ----------------------------------------------------------------------------------------------
# Steady state (docs/method.md §3; Mazor Eq. 9).
steady_state:
  # DECISION (the raw V(z;t) is smoothed over one screw period): a centred sliding mean, so the
  # detected time estimates when the signal enters the band without lag (workflow_scripts/bridge/throughput.py).
  tolerance: 0.10           # -, S(z;t) below this on every station counts as steady
  smoothing_turns: 1        # screw periods of the centred sliding mean applied to V(z;t) before testing S
  reference_window_turns: 3 # late window (screw periods) that defines V_steady(z)
  hold_turns: 1             # screw periods S must stay below tolerance on every station (docs/method.md §3: one)
  # t* = 0 (recording start) at t = t_ref + k T_S: absolute = whole multiples of T_S (docs/method.md §3);
  # dem_recording = t_ref is the DEM's recording start (run.json), for short scenes whose recording
  # does not start on a multiple of T_S. Either way t* = 0 is one fixed screw angle (recorded).
  phase_origin: absolute    # absolute | dem_recording

# ----------------------------------------------------------------------------------------------
# Coarse graining on the inlet plane z1 (docs/method.md §4; Mazor §3.1, Eqs. 6-8, 10-12).
coarse_graining:
  nx: 39                    # nodes along x (Mazor)
  ny: 25                    # nodes along y (Mazor)
  side: 0.05                # m, l = 5 cm; dx = l/(nx+1), dy = l/(ny+1)
  width_over_radius: 2.5    # -, D = 2.5 r_P (Mazor: D = 0.225 cm)
  turns: 5                  # screw turns averaged at fixed phase (Eq. 11; Mazor N = 5)
  # Near the chamber walls (docs/inlet_coupling.md). eq10 + none is the paper's rule: the nodes stay
  # a width D off the walls (Eq. 10) and the FEM inlet band outside them follows regrid.outside_policy.
  # section + mirror: nx x ny cell-centred nodes over the whole w x w section, mirror particles within
  # D of each wall (double images at corners), so the flux is measured up to the walls and the cells'
  # sum is the flow through the whole section (coarse_graining.side then unused).
  grid: eq10                # eq10 | section
  wall_correction: none     # none | mirror
  # DECISION (Mazor does not say how Fig. 9 was binned): mass-weighted means of the particles in
  # axial bins of width profile_bin_over_width x D over all profile snapshots of the recording window.
  profile_bin_over_width: 1.0  # -, Fig. 9 bin width / D

# ----------------------------------------------------------------------------------------------
# Regrid onto the FEM inlet nodes (docs/method.md §5; Mazor Eqs. 13-14).
regrid:
  # What the FEM inlet imposes (docs/inlet_coupling.md). flux: v_FEM = <q_z>/rho_in, <q_z> the
  # phase-averaged CG solid volume flux density sum_j V_j v_z,j phi, so the FEM takes in exactly the
  # solid volume the CG sees crossing z1. velocity: the paper's CG velocity <p_z>/<rho> at rho_in
  # (fem.inlet_relative_density), which overfeeds by rho_in/<nu> wherever the DEM powder is looser
  # than rho_in (measured: FEM inflow 1.9-2.1 x the DEM's solid flow on the ci and demo feeds).
  coupling: flux              # flux | velocity
  # Flux coupling: Keys samples the CG field at the FEM nodes (Eqs. 13-14), which misses the flow
  # by a few % on coarse FEM inlets; conservative scales each phase so the FEM's own face integral
  # (its P1 nodal weights) equals the CG flow, point keeps the Keys values (velocity coupling: point).
  transfer: conservative      # conservative | point
  # The FEM inlet is the whole chamber section (side w = 6 cm), the CG nodes span only the square of
  # side l - 2 dx (Eq. 10 keeps them a distance D off the walls), so a band of FEM inlet nodes lies
  # outside the CG data. DECISION (a stated policy, docs/method.md §5; workflow_scripts/bridge/keys.py):
  #   nearest_valid: masked CG nodes take the nearest defined CG node's value, FEM nodes outside the
  #                  CG node rectangle take the interpolant at the nearest point of the rectangle;
  #   zero:          masked CG nodes and FEM nodes outside the rectangle get 0 m/s.
  # nearest_valid keeps the DEM inflow rate near the walls (no artificial wall no-slip); the sidecar
  # inlet_velocity_dem.json reports how many nodes each rule touched.
  outside_policy: nearest_valid  # nearest_valid | zero
  # CG nodes whose solid fraction is below this are masked too (then follow outside_policy). 0 = the
  # paper's rule (only nodes with no particle within D are undefined). Why and when to raise it:
  # workflow_scripts/bridge/regrid.py (source_mask) and docs/decisions.md. Coupling velocity only.
  min_solid_fraction: 0.0

# ----------------------------------------------------------------------------------------------
# FEM compaction (docs/method.md §6).
fem:
  dimension: 3              # 3 = full 3-D, 2 = plane strain in the (y, z) section
  material: config/materials/mcc_ph101.yaml
  inlet_relative_density: 0.30   # - (Mazor §2.4: tapped 0.47 g/cm^3 / true 1.56 g/cm^3)
  friction_roll: 0.40       # - Coulomb (Mazor §2.4)
  friction_cheek: 0.40      # - Coulomb (Mazor §2.4)
  # Chamber walls (top/bottom y = +-w/2 and, in 3-D, the tapered side walls, z1..z2; in plane strain
  # the walls y = +-w/2). DECISION: frictionless, as in Mazor §2.4, which gives Coulomb friction on the
  # rolls and the cheek plates only. Measured on the 3-D tapered chamber (5 x 7 x 10, uniform feed):
  # 0 converges in 74 spin-up steps; 0.4 (the cheek plates' value) ends as a
  # jammed near-wall plug at rho 0.996 and 237 MPa (peak roll pressure 65 MPa against 25); in plane
  # strain 0 and 0.4 give the same gap density to 0.05 %.
  friction_chamber: 0.0     # - Coulomb
  # Cap flow rule (freefem/common/barotropic_cap.idp): associated | corner. Absent: associated in 3-D,
  # corner in plane strain. Measured (uniform feed, rho_gap 0.57): the 3-D tapered chamber
  # jams with corner and converges with associated (74 spin-up steps); in plane strain corner
  # converges under refinement (9x12/13x18/19x27: gap pressure 19.76/19.01/18.57 MPa, order 1.3),
  # associated does not (21.0/18.0/14.2 MPa: the section mean at the free outlet keeps falling; the
  # roll force converges, 147/134/132 kN/m, and the gap density stays within 1.6 % of the balance).
  # cap_flow_rule: associated
  outlet: traction_free     # traction_free | roll_speed: outlet at the narrowest gap (2-D; see freefem/fem/plane_strain/forms.idp)
  # Compaction model. barotropic: every deforming cell pinned to the DPC cap, p = p_cap(rho, q), no
  # elasticity (both dimensions, steady and periodic; freefem/common/barotropic_cap.idp). dpc: the
  # elastoplastic density-dependent DPC (Mazor Eqs. 1-5: shear line, transition, cap, elasticity,
  # irreversible hardening), plane strain, steady (local pseudo-time) or periodic (then physical
  # time at fem.time.step, fem.dpc.max_gap_courant), on the region between the rolls
  # (fem.dpc.inlet_angle_deg).
  model: barotropic
  dpc:
    # the face of inlet_face fixed. 12.5 deg with the flux inlet: the face where the screw has to push, not pull. The
    # feed pressure the flux inlet needs (uniform-feed, 11 x 16) is +5.7 MPa at 10 deg, -13 kPa at
    # 12.5, -97 kPa at 15, -60 kPa at 30: beyond ~12 deg (Johanson's nip angle for this feed, 11.9)
    # the face would have to pull the powder in, the feed zone loosens below the feed density and the
    # run converges on no mesh; at 12.5 deg it converges on three (docs/decisions.md).
    inlet_angle_deg: 12.5
    # fixed: the face at inlet_angle_deg; fill: the face moves with the feed, at fill_angle_factor x
    # the angle upstream of which powder at the feed density moving with the rolls would carry more
    # than the feed (Johanson's no-slip density = fem.inlet_relative_density). DECISION fill, 1.12:
    # the factor puts the uniform-feed-dpc face (fill angle 11.17 deg) at 12.51 deg, where its feed
    # pressure changes sign; on the 12.5-degree face feeds asking rho_gap 0.85 fail (the density
    # leaves (0, 1)), at the fill angle they settle with the screw pushing (docs/decisions.md,
    # "Inlet face at the fill angle")
    inlet_face: fill          # fixed | fill
    fill_angle_factor: 1.12
    inlet: flux               # flux | velocity
    inlet_pressure: 0.0       # Pa, the inflowing powder's isotropic pressure (flux: start value)
    density_floor: 0.0        # -, no shear dilation below this density (0: none; -1: the feed density)
    floor_fade: 0.05          # -
    cfl: 0.1                  # -, cell transits per local pseudo-time step
    max_local_step: 2.0       # s
    max_steps: 3000
    steady_tolerance: 1.0e-4  # -, as fem.time.spinup_tolerance (11 x 16: steady after ~400 steps)
    newton_tolerance: 1.0e-6  # -, |du| / |u|
    max_newton_iterations: 40
    jacobian_elastic: 1.0e-3  # -, keeps cells at the tension apex (zero tangent) solvable
    # upwind order of carrying the stress and plastic density with the powder (1 | 2). DECISION 2:
    # with 1 the roll force fell 2-3 % per refinement (107.8 / 104.7 / 102.4 kN/m on 9x12 / 13x18 /
    # 19x27), with 2 it is flat to 0.5 % (97.6 / 98.0 / 97.6), at 15-20 % more time per step
    carry_order: 2
    contact: multiplier       # penalty | multiplier: the rolls' no-penetration condition
    # 3-D, physical time: a step whose Newton iteration does not converge is rerun as 2, 4, ...
    # 2^max_step_cuts substeps (0: never). DECISION 3: a rotating lobe through the column-flux inlet
    # left 10 of 150 steps (dt 0.025 s, 7 x 10 x 3) cycling at |R| ~1e-2 of its start without it
    max_step_cuts: 3
    # a step that can be cut is cut after this many Newton iterations (converging steps of the lobe
    # above needed at most 15; the cycling ones never converged within 40)
    cut_after_iterations: 20
    # fem.time.mode periodic: the largest roll speed x fem.time.step / gap cell (gap / (inlet_ny - 1)).
    # DECISION 4: Newton converged on every step at 3.9 (11 x 16, dt 0.025 s) and on none at 7.9
    # (dt 0.05 s: 40 iterations, the gap pressure fell to a fifth). Accuracy asks less: the roll force
    # carries a first-order step error (bench/bench_dpc_time_step.py, docs/decisions.md)
    max_gap_courant: 4.0
    # The Coulomb regularisation is fem.solver.slip_regularization's (1e-3). Measured (11 x 16):
    # 1e-2 -> 1e-3 moves the gap pressure -0.8 %, the peak +0.7 %, the force -0.2 %; 1e-3 -> 1e-4
    # -0.07 %, +0.07 %, -0.02 % (and 1.5 x the time).
  mesh:
    inlet_nx: 20            # FEM inlet nodes across x (Mazor: 61 x 20 inlet nodes)
    inlet_ny: 61            # FEM inlet nodes across y (2-D: odd keeps the mesh mirror-symmetric about y = 0)
    n_axial: 40             # element layers from z1 to the gap (2-D: segments along each roll arc, z2..z4)
    roll_grading: 8.0       # -, 2-D: roll-arc segment length at the entry / at the gap (geometric in angle)
    # 3-D velocity element P1 | P1b | P2. DECISION P2: on the uniform feed (5 x 7 inlet nodes,
    # 10 layers) P1 and P1b (same numbers to 6 digits: the bubble does not relieve the volumetric
    # term) let the gap density overshoot to ~0.9 until a gap cell reached rho = 1; P2 passed the
    # overshoot as the plane-strain P2 solver does. Cost on the shared 2-core VM, 5 x 7 x 10 layers:
    # P2 6.7k DOFs 0.20 s per linear solve (~13 per step, 7 s per step), P1b 4.8k 0.03 s, P1 1.2k
    # 0.0075 s; 7 x 9 x 14 layers: P2 17k DOFs 0.7 s per solve, ~50 s per step.
    velocity_element_3d: P2
  time:
    step: 0.05              # s, FEM time step (Mazor ribbon slices every 0.05 s)
    screw_periods: 3        # screw periods simulated before recording stops
    spinup_step: 2.0        # s, largest (local) pseudo-time step of the spin-up to the mean-feed steady state (0.5: 97 steps, 2: 57 at CI size)
    # -, spin-up local pseudo-time step per cell = this x h / max(|u|, plug speed), capped by spinup_step.
    # DECISION: 0.5, not 1. The density enters the mean stress explicitly (pCap(rho^n); only
    # dt K_t (div u - div u^n) is implicit, freefem/fem/plane_strain/forms.idp), and at high density (stiff
    # K_t) that lag sustains an oscillation at CFL 1. Measured (uniform feed 2.65 mm/s, rho_gap 0.76,
    # 11 x 16 mesh): CFL 1 never met the density-rate criterion in 200 steps (a +-1 % oscillation of the
    # centre-line density just upstream of the gap, period ~6 steps); CFL 0.5 converged in 90 steps
    # (21 x 24: 241 steps). At rho_gap 0.57 (21 x 24): 114 steps at 0.5, ~85 at 1.
    spinup_cfl: 0.5
    # steady: the steady state under the period-mean inlet is the result (exact for a one-phase
    # feed; loses the screw-period variation of a DEM feed). periodic: then physical time with the
    # periodic inlet: transient screw periods until the gap series repeats (max_transient_periods,
    # periodic_tolerance below), then fem.time.screw_periods recorded (a one-phase feed settles first).
    mode: periodic
    spinup_max_steps: 200   # spin-up steps before the run is declared not steady
    # mode periodic, one-phase feed (both dimensions, freefem/common/settle_mean_feed.idp): after
    # the local pseudo-time spin-up, steps of fem.time.step with the period-mean feed until the
    # spin-up criteria hold with the recorded scheme; the local spin-up alone leaves the dilated feed
    # zone ~3 % too full, and a recorded run started there first expels that mass. 0 skips it. A feed with more than one distinct
    # phase skips it and runs transient periods instead, after the optional pass below.
    settle_max_steps: 2000
    # mode periodic, feed with more than one distinct phase: a settling pass of this physical-time
    # step [s] under the feed's mean (as the time loop samples it) between the spin-up and the
    # transient periods, at most transient_settle_max_steps steps; 0 = none (the default). It ends
    # once the spin-up criteria hold on every step for transient_settle_hold_periods screw periods.
    transient_settle_step: 0.0
    transient_settle_hold_periods: 2.0
    transient_settle_max_steps: 200
    # mode periodic, feed with more than one distinct phase (both dimensions, freefem/common/transient_periods.idp):
    # after the spin-up, whole screw periods with the periodic inlet ("transient" in steps.csv) until
    # the gap density and the gap pressure repeat, max_k |f_c(t_k) - f_c-1(t_k)| / mean |f_c| <
    # periodic_tolerance at the period's steps t_k, and the period's mass in = mass out within
    # record_mass_tolerance; then fem.time.screw_periods are recorded. Not periodic after
    # max_transient_periods: the stage refuses the run. fem.time.step must divide T_S.
    # DECISION 5e-3: the pressure moves ~3 x as much as the density (p_b is steep), so this holds the
    # density to ~0.15 %. Measured (11 x 16 mesh): analytic lobe x +-40 % flow pulsation, dt 0.05 s:
    # 13 periods to 5e-3 (~17 to 1e-3; the changes fall by ~0.66 per period down to 3e-6, no floor);
    # ci DEM feed, dt 0.0125 s: 4 periods, then a floor of 2e-3 (density) / 4e-3 (pressure) set by one
    # phase per period whose Picard iteration stalls at residual 2-7e-4 (fem.solver.tolerance 1e-4).
    # The same feed at dt 0.025 s was not periodic in 30 periods (changes 4 % / 40 %, a fifth of the
    # steps above the Picard tolerance): a DEM feed needs the finer step. (0.025 s is refused for
    # that feed: it samples the 125 phases with a mean inflow 1.14 % off, workflow_scripts/fem/balance.py.)
    max_transient_periods: 30
    periodic_tolerance: 5.0e-3  # -, cycle-to-cycle change of the gap density and pressure series
    spinup_tolerance: 1.0e-3  # -, spin-up ends when |mass_in - mass_out| / mass_in and max|drho/dt| g / (omega R) are below this
    # DECISION: start from the mass-balance nip (rho h = rho_gap g / 2, rho_gap from the a-priori balance);
    # from rho_in everywhere the spin-up passes through a starved nip first and takes longer.
    prefill_nip: true
    record_mass_tolerance: 0.01   # -, largest |mass_in - mass_out| / mass_in: per recorded step (steady feed) or per screw period (periodic feed)
    # 3-D: the first spin-up step is spinup_step / 8, at most this [s] (the 2-D spin-up starts at
    # spinup_step / 8). A long first step overfills the prefilled nip: ci DEM feed with spinup_step 8 s
    # (first step 1 s) reached rho = 1 in a gap cell at step 13; with 0.25 s it converges in 61 steps.
    spinup_first_step: 0.25
    # 3-D: spin-up steps whose mass imbalance is above this use fem.solver.spinup_far_tolerance
    spinup_far_imbalance: 0.01
  solver:
    tolerance: 1.0e-6       # relative residual of the nonlinear solve
    max_iterations: 60
    spinup_tolerance: 1.0e-4  # -, nonlinear tolerance during the spin-up (1e-3 left Picard noise above the spin-up density-rate test at 21 x 32)
    # 3-D: nonlinear tolerance of the spin-up steps far from the steady state (fem.time.spinup_far_imbalance);
    # measured on the ci DEM feed: 473 instead of 630 linear solves, the same steady state (gap density
    # to 3e-5, gap pressure to 3e-4)
    spinup_far_tolerance: 1.0e-3
    # 3-D: a Picard map after the first of a step reuses the last factorised matrix,
    # u + A0^-1 (b(u) - A(u) u), while each map reduces the residual by at least this factor, else it
    # refactorises (0: every map assembles and factorises, the 2-D scheme). The residual is a linear
    # form (~0.07 s on the 5 x 7 mesh) against ~0.2 s for assembling and factorising A. Measured (ci DEM
    # feed, 5 x 7 x 10 mesh, 2-core VM): 0.5 -> 269 factorised + 163 frozen maps, 91 s; 0.9 ->
    # 132 + 326, 78 s; 0 -> 412 factorised, 112 s; the same steady state (gap density to 1.5e-4).
    frozen_matrix_contraction: 0.9
    anderson_depth: 5       # Anderson-mixing history of the Picard iteration (2-D)
    anderson_damping: 1.0   # -, mixing parameter beta in (0, 1]
    rate_regularization: 1.0e-3  # 1/s, strain rate below which the plastic powder is treated as viscous (eta <= B'X / (3 this))
    # -, Coulomb law regularisation velocity / roll surface speed. The nip's real slip is 1-3 % of
    # the roll speed; at 0.01 it was of the regularisation's size and the stick/slip edge (nip angle)
    # moved with the mesh (3-25 deg); at 1e-3 the contact slips up to the neutral point and the
    # integral quantities change by < 0.2 % (uniform-feed, 11 x 16)
    slip_regularization: 1.0e-3
    contact_penalty: 1000.0 # -, roll and wall no-penetration penalty in units of (2 eta + dt K_t) / h
  output:
    vtk_every: 10           # recorded steps between .vtu snapshots (0 = last only is not written)
    spinup_vtk_every: 0     # 3-D: spin-up steps between vtk/spinup_NNNN.vtu snapshots (0 = none; shows where a spin-up gains mass)
    slip_threshold: 0.95    # -, tau / (mu p_n) below which the roll contact counts as sticking (nip angle)

# ----------------------------------------------------------------------------------------------
# Materials stage (rules/materials.smk): plots of the DPC material fem.material and the closed-die
# verification of the FreeFEM return map (freefem/common/dpc_return.idp) against workflow_scripts/materials/dpc.py (docs/method.md §9).
materials:
  plot_densities: [0.3, 0.4, 0.5, 0.6, 0.7, 0.8]   # -, relative densities of the p-q yield-surface plot
  die_check:                # FreeFEM closed-die case (freefem/materials/die_compaction.edp)
    rho_start: 0.30         # -, stress-free start (Mazor's inlet density); >= the material's rho_min
    rho_end: 0.80           # -, final in-die relative density; <= the material's rho_max
    steps: 100              # logarithmic compaction increments (same increments in the Python twin)
    nx: 2                   # elements across (x2 triangles per cell)
    ny: 2                   # elements along the punch axis
    side: 0.01              # m, block width = initial height
    newton_tolerance: 1.0e-9  # -, equilibrium residual / internal-force norm
    max_iterations: 30      # Newton iterations per step before the case fails
    axial_tolerance: 0.01   # -, max relative axial-stress difference FreeFEM vs Python (acceptance: 1 %)
    ratio_tolerance: 0.02   # -, max relative difference of radial/axial stress ratio (acceptance: 2 %)

# ----------------------------------------------------------------------------------------------
# Ribbon assembly (docs/method.md §7; Mazor §5).
ribbon:
  slice_interval: 0.05      # s (Mazor)
  edge_offset: 0.005        # m, time series 5 mm from each cheek plate (Mazor Fig. 18)

# ----------------------------------------------------------------------------------------------
# Johanson rolling theory (analytical scene and FEM cross-check).
# The wall friction angle is phi_w = atan(fem.friction_roll) (the FEM's roll friction, 21.8 deg);
# K and P_max(rho) come from the closed-die curve of fem.material (workflow_scripts/johanson/operating_point.py).
johanson:
  # deg, delta_E (Jenike shear cell). For MCC the roll-compaction papers that apply Johanson's
  # model, Bindhumadhavan et al. 2005 (Chem. Eng. Sci. 60, 3891) and Reynolds et al. 2010 (Comput.
  # Chem. Eng. 34, 1049), work with delta_E of roughly 40-45 deg (recalled, not re-checked against
  # the papers, so no exact figure is quoted). DECISION: 40 deg, a representative
  # value; change it here, the nip angle grows with it (results/<scene>/johanson/nip_angle.png).
  effective_friction_angle_deg: 40.0
  die_curve: rigid_plastic          # rigid_plastic | elastoplastic: which closed-die curve of fem.material
  die_curve_points: 120             # -, densities sampled on the elastoplastic die curve (interpolated)
  compressibility_window: nip       # nip: fit ln(sigma_ax) vs ln(rho) over [rho(nip angle), rho_gap]; gap: local slope
  profile_points: 301               # -, roll angles in profile.csv (0 .. slip limit pi/2 - nu)
  sweep:                            # process speeds (Reynolds et al. 2010 mass balance), feed rate = c_s x screw speed
    screw_rpm_min: 12.0             # rpm
    screw_rpm_max: 96.0             # rpm
    points: 29                      # -, screw speeds per roll speed
    roll_rpm: [3.0, 6.0, 12.0]      # rpm, roll speeds (one curve each)

# ----------------------------------------------------------------------------------------------
# Where LIGGGHTS and FreeFEM run (docs/cluster.md). Changes no result: not a rerun trigger.
software:
  runtime: host                     # host: the Debian tools on PATH | podman: inside `image`
  image: localhost/rollsim:bookworm # podman image, built by envs/build-images.sh
  container: null                   # the rules' container: for --software-deployment-method apptainer
                                    # (e.g. /path/to/rollsim.sif, built from the podman image, docs/cluster.md)
