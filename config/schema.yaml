$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  rollsim configuration (config/config.yaml merged with a scene overlay). SI units throughout.
  Checked by snakemake.utils.validate before any job; cross-field rules are in
  workflow_scripts/common/validation.py. Unknown keys are refused (additionalProperties: false) so a typo
  cannot silently fall back to a default.
type: object
additionalProperties: false
required: [scene, seed, feed, compaction, geometry, operation, dem, steady_state, coarse_graining, regrid, fem, ribbon, johanson]

$defs:
  positive: {type: number, exclusiveMinimum: 0}
  nonnegative: {type: number, minimum: 0}
  fraction: {type: number, minimum: 0, maximum: 1}
  length: {type: number, exclusiveMinimum: 0, maximum: 10, description: "m"}

properties:
  scene:
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
    description: scene name; results go to results/<scene>/
  case:
    type: ["string", "null"]
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
    default: null
    description: case name inside a sweep (set by rules/sweep.smk); null outside sweeps
  sweep:
    type: object
    additionalProperties: false
    default: {table: null, reference: null}
    properties:
      table: {type: ["string", "null"], default: null, description: "sweep table path (TSV/CSV), relative to the repository root or absolute"}
      reference: {type: ["string", "null"], default: null, description: "knob ladder: the case the others are measured against (run time against error); null = a plain sweep"}
  seed:
    type: integer
    minimum: 10001
    maximum: 2147483647
    description: master random seed (LIGGGHTS needs primes > 10000; primality is a cross-field check)

  feed:
    type: object
    additionalProperties: false
    required: [source]
    properties:
      source: {enum: [dem, uniform, analytic, file], description: "where the FEM inlet velocity comes from"}
      uniform_velocity: {$ref: "#/$defs/positive", default: 0.01, description: "m/s, axial inlet velocity (source=uniform)"}
      analytic:
        type: object
        additionalProperties: false
        default: {}
        properties:
          mean_velocity: {$ref: "#/$defs/positive", default: 0.01, description: "m/s"}
          amplitude: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.5, description: "- relative lobe amplitude"}
      file: {type: ["string", "null"], default: null, description: "inlet-velocity file for source=file"}

  compaction:
    type: object
    additionalProperties: false
    properties:
      model: {enum: [fem, johanson], default: fem, description: "fem runs FreeFEM; johanson answers analytically"}

  geometry:
    type: object
    additionalProperties: false
    required: [screw, casing, hopper, chamber, rolls, stations, mesh]
    properties:
      screw:
        type: object
        additionalProperties: false
        required: [length, pitch, flight_thickness, flight_diameter, shaft_diameter]
        properties:
          length: {$ref: "#/$defs/length"}
          pitch: {$ref: "#/$defs/length"}
          flight_thickness: {$ref: "#/$defs/length"}
          flight_diameter: {$ref: "#/$defs/length"}
          shaft_diameter: {$ref: "#/$defs/length"}
          handedness: {enum: [right, left], default: right}
      casing:
        type: object
        additionalProperties: false
        required: [radius]
        properties:
          radius: {$ref: "#/$defs/length"}
      hopper:
        type: object
        additionalProperties: false
        required: [z_start, length, half_width, height]
        properties:
          z_start: {$ref: "#/$defs/nonnegative", description: "m, from the screw's rear end"}
          length: {$ref: "#/$defs/length"}
          half_width: {$ref: "#/$defs/length"}
          height: {$ref: "#/$defs/length"}
      chamber:
        type: object
        additionalProperties: false
        required: [side]
        properties:
          side: {$ref: "#/$defs/length", description: "m, w"}
      rolls:
        type: object
        additionalProperties: false
        required: [diameter, width, gap, center_z]
        properties:
          diameter: {$ref: "#/$defs/length"}
          width: {$ref: "#/$defs/length"}
          gap: {$ref: "#/$defs/length", description: "m, FEM gap"}
          center_z: {type: number, description: "m, z4"}
          cheek_extent: {$ref: "#/$defs/nonnegative", default: 0.01}
      stations:
        type: object
        additionalProperties: false
        required: [z0, z1, z2, z3, z4]
        properties:
          z0: {type: number}
          z1: {type: number}
          z2: {type: number}
          z3: {type: number}
          z4: {type: number}
      mesh:
        type: object
        additionalProperties: false
        properties:
          segments_per_turn: {type: integer, minimum: 8, maximum: 720, default: 36, description: "-, facets per 2*pi around the screw axis (shaft, casing, end-plate hole)"}
          flight_segments_per_turn: {type: integer, minimum: 8, maximum: 720, default: 36, description: "-, facets per turn of the helical flight"}
          roll_segments_per_turn: {type: integer, minimum: 8, maximum: 1440, default: 72, description: "-, facets per 2*pi around each roll (a vertex sits at the nip)"}
          axial_segment: {$ref: "#/$defs/length", default: 0.005}
          z2_tolerance: {$ref: "#/$defs/positive", default: 0.002}

  operation:
    type: object
    additionalProperties: false
    required: [screw_rpm, roll_rpm]
    properties:
      screw_rpm: {$ref: "#/$defs/positive", maximum: 1000, description: "rpm"}
      roll_rpm: {$ref: "#/$defs/positive", maximum: 100, description: "rpm"}

  dem:
    type: object
    additionalProperties: false
    properties:
      gap: {$ref: "#/$defs/length", description: "m, DEM roll gap"}
      particle:
        type: object
        additionalProperties: false
        properties:
          density: {$ref: "#/$defs/positive", description: "kg/m^3"}
          radius: {$ref: "#/$defs/length"}
          radius_spread: {type: number, minimum: 0, exclusiveMaximum: 1}
          radius_classes: {type: integer, minimum: 1, maximum: 50, default: 5, description: "-, equally likely evenly spaced radius classes discretising the uniform distribution"}
          youngs_modulus: {$ref: "#/$defs/positive", description: "Pa"}
          poisson_ratio: {type: number, exclusiveMinimum: -1, exclusiveMaximum: 0.5}
      wall:
        type: object
        additionalProperties: false
        properties:
          youngs_modulus: {$ref: "#/$defs/positive"}
          poisson_ratio: {type: number, exclusiveMinimum: -1, exclusiveMaximum: 0.5}
      restitution: &pair01
        type: object
        additionalProperties: false
        required: [particle_particle, particle_wall]
        properties:
          particle_particle: {type: number, exclusiveMinimum: 0, maximum: 1}
          particle_wall: {type: number, exclusiveMinimum: 0, maximum: 1}
      friction: &pairpos
        type: object
        additionalProperties: false
        required: [particle_particle, particle_wall]
        properties:
          particle_particle: {$ref: "#/$defs/nonnegative", maximum: 10}
          particle_wall: {$ref: "#/$defs/nonnegative", maximum: 10}
      rolling_friction: *pairpos
      rolling_model: {enum: [cdt, epsd, epsd2]}
      timestep: {$ref: "#/$defs/positive", maximum: 0.01, description: "s"}
      output_interval: {$ref: "#/$defs/positive", description: "s, Delta t"}
      hopper_fill:
        type: object
        additionalProperties: false
        default: {}
        properties:
          depth: {$ref: "#/$defs/length", default: 0.01, description: "m, height of the insertion box at the top of the hopper"}
          volume_fraction: {type: number, exclusiveMinimum: 0, maximum: 0.6, default: 0.35, description: "-, solid fraction the insertion box is topped up to"}
          interval: {$ref: "#/$defs/positive", default: 0.05, description: "s, top-up period"}
      profile_every: {type: integer, minimum: 1, default: 5, description: "output intervals between profile/ snapshots"}
      restart_every: {type: integer, minimum: 1, default: 50, description: "output intervals between restart files"}
      neighbor_skin_ratio: {type: number, exclusiveMinimum: 0, maximum: 2, default: 0.4, description: "-, LIGGGHTS neighbour skin as a multiple of the largest particle radius"}
      mpi_processes: {type: integer, minimum: 1, maximum: 64, default: 1, description: "LIGGGHTS MPI processes (mpirun -np)"}
      knobs:
        type: object
        additionalProperties: false
        properties:
          stiffness_scale: {$ref: "#/$defs/positive", maximum: 1, default: 1.0}
          size_scale: {type: number, minimum: 0.1, maximum: 10, default: 1.0}
          prefill: {type: boolean, default: false}
          prefill_channel_radius_scale: {type: number, minimum: 0.8, maximum: 1.0, default: 1.0, description: "-, screw-channel pre-fill packed at this fraction of the particle radii (< 1 overlaps, relaxed during dem.phases.relax_time)"}
          prefill_chamber_radius_scale: {type: number, minimum: 0.8, maximum: 1.0, default: 1.0, description: "-, chamber (z1..z4) pre-fill packed at this fraction of the particle radii (< 1 overlaps, relaxed during dem.phases.relax_time)"}
      phases:
        type: object
        additionalProperties: false
        properties:
          loading_time: {$ref: "#/$defs/nonnegative", description: "s"}
          relax_time: {type: number, minimum: 0, maximum: 10, default: 0.0, description: "s, displacement-capped, damped relaxation of the pre-fill at the start of loading (<= loading_time)"}
          loading_screw_fraction: {type: number, exclusiveMinimum: 0, maximum: 1}
          transient_time: {$ref: "#/$defs/nonnegative", description: "s"}
          steady_turns: {type: integer, minimum: 1}
      guards:
        type: object
        additionalProperties: false
        properties:
          max_lost_fraction: {$ref: "#/$defs/fraction"}
          max_overlap_ratio: {type: number, exclusiveMinimum: 0, maximum: 1}
          rayleigh_fraction: {type: number, exclusiveMinimum: 0, maximum: 1}

  steady_state:
    type: object
    additionalProperties: false
    properties:
      tolerance: {type: number, exclusiveMinimum: 0, maximum: 1, description: "-, S(z;t) (Eq. 9) below this on every station counts as steady"}
      smoothing_turns: {type: number, minimum: 0, maximum: 20, description: "screw periods of the centred sliding mean applied to V(z;t) before S is tested (0 = raw)"}
      reference_window_turns: {type: number, exclusiveMinimum: 0, maximum: 100, description: "screw periods at the end of the run whose mean V defines V_steady(z)"}
      hold_turns: {type: number, exclusiveMinimum: 0, maximum: 20, default: 1, description: "screw periods S must stay below tolerance on every station to count as steady (docs/method.md §3: one)"}
      phase_origin: {enum: [absolute, dem_recording], default: absolute, description: "recording (t* = 0) starts at t_ref + k T_S; t_ref = 0 (absolute, docs/method.md §3) or the DEM's recording start from run.json (dem_recording)"}

  coarse_graining:
    type: object
    additionalProperties: false
    properties:
      nx: {type: integer, minimum: 4, maximum: 2000, description: "CG nodes along x (>= 4: the bicubic regrid needs 4 per direction)"}
      ny: {type: integer, minimum: 4, maximum: 2000, description: "CG nodes along y (>= 4: the bicubic regrid needs 4 per direction)"}
      side: {$ref: "#/$defs/length", description: "m, l, side of the CG square centred on the axis at z1; dx = l/(nx+1)"}
      width_over_radius: {$ref: "#/$defs/positive", description: "-, D / r_P (r_P after dem.knobs.size_scale)"}
      turns: {type: integer, minimum: 1, description: "screw turns N averaged at fixed phase (Eq. 11)"}
      grid: {enum: [eq10, section], default: eq10, description: "eq10 = the paper's nx x ny nodes over the square of side l, l/(n+1) apart, kept a width D off the walls (Eq. 10); section = nx x ny cell-centred nodes over the whole chamber section w x w, up to half a cell from the walls (side is not used; needs wall_correction mirror to measure the walls)"}
      wall_correction: {enum: [none, mirror], default: none, description: "none = the bare kernel (fields within D of a wall lose the weight beyond it: 1/2 on the wall); mirror = image particles across each flat chamber wall within D, double images at corners (needs grid section)"}
      profile_bin_over_width: {type: number, exclusiveMinimum: 0, maximum: 20, default: 1.0, description: "-, axial bin width for the mean velocity profile versus z (Fig. 9) in units of D"}

  regrid:
    type: object
    additionalProperties: false
    properties:
      coupling: {enum: [flux, velocity], default: flux, description: "what the FEM inlet imposes: flux = v_FEM = <q_z>/rho_in with <q_z> the phase-averaged CG solid volume flux density (the FEM takes in the DEM's solid volume flow); velocity = the CG velocity <p_z>/<rho> at rho_in (Mazor; overfeeds by rho_in/<nu> pointwise)"}
      transfer: {enum: [conservative, point], default: conservative, description: "flux coupling only: conservative = Keys point values scaled per phase so the FEM's inlet face integral (its own nodal weights) equals the CG's flow through the section; point = Keys values as they are (biased by a few % on coarse FEM inlets). The velocity coupling always uses point values"}
      outside_policy: {enum: [nearest_valid, zero], description: "FEM inlet nodes outside the CG node rectangle and masked CG nodes: nearest_valid = clamp onto the rectangle and fill masked nodes from the nearest defined node; zero = 0 m/s there"}
      min_solid_fraction: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.0, description: "CG nodes with a solid fraction below this count as masked (a loose free-surface fringe); 0 = only nodes with no particle within D. Coupling velocity only (the flux is defined everywhere)"}

  fem:
    type: object
    additionalProperties: false
    properties:
      dimension: {enum: [2, 3]}
      material: {type: string, description: "material file (relative to the repository root or absolute)"}
      inlet_relative_density: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
      friction_roll: {$ref: "#/$defs/nonnegative", maximum: 2}
      friction_cheek: {$ref: "#/$defs/nonnegative", maximum: 2}
      friction_chamber: {$ref: "#/$defs/nonnegative", maximum: 2, default: 0.0, description: "-, Coulomb friction of the chamber walls z1..z2 (Mazor: none)"}
      cap_flow_rule: {enum: [associated, corner], description: "where a deforming cell sits on the DPC cap (absent: associated in 3-D, corner in plane strain)"}
      model: {enum: [barotropic, dpc], default: barotropic, description: "compaction model: barotropic (cap flow, both dimensions, steady and periodic) or dpc (elastoplastic density-dependent DPC; both dimensions, steady and periodic)"}
      dpc:
        type: object
        additionalProperties: false
        description: "the elastoplastic model (fem.model dpc, freefem/fem/plane_strain/elastoplastic.edp)"
        properties:
          inlet_angle_deg: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 90, description: "deg, roll angle of the inlet face between the rolls, from the narrowest gap"}
          inlet_face: {enum: [fixed, fill], description: "fixed: the inlet face at inlet_angle_deg; fill: at fill_angle_factor x the fill angle of the feed's a-priori gap density (where powder at the feed density moving with the rolls carries the feed)"}
          fill_angle_factor: {type: number, minimum: 1, maximum: 3, description: "-, the fill rule's face angle over the fill angle (inlet_face fill)"}
          inlet: {enum: [flux, velocity], description: "flux: the feed's volume flux held, its profile free under a uniform feed pressure; velocity: the mapped inlet velocity prescribed"}
          inlet_pressure: {$ref: "#/$defs/nonnegative", description: "Pa, isotropic pressure of the inflowing powder and of the initial state (flux inlet: the feed pressure's start value)"}
          density_floor: {type: number, maximum: 1, description: "-, relative density below which shear does not dilate the powder (0: none; negative: fem.inlet_relative_density)"}
          floor_fade: {$ref: "#/$defs/positive", maximum: 1, description: "-, density range above the floor over which the shear dilatancy fades in"}
          cfl: {type: number, exclusiveMinimum: 0, maximum: 10, description: "-, local pseudo-time step = this x cell size / speed"}
          max_local_step: {$ref: "#/$defs/positive", description: "s, cap on the local pseudo-time step"}
          max_steps: {type: integer, minimum: 1, maximum: 1000000, description: "pseudo-time steps before the run is declared not steady"}
          steady_tolerance: {type: number, exclusiveMinimum: 0, maximum: 1, description: "-, steady when |m_in - m_out| / m_in and max|drho/dt| g / (omega R) are below this"}
          newton_tolerance: {type: number, exclusiveMinimum: 0, maximum: 1, description: "-, relative velocity update |du| / |u| that ends a step's Newton iteration"}
          max_newton_iterations: {type: integer, minimum: 1, maximum: 1000}
          jacobian_elastic: {$ref: "#/$defs/nonnegative", maximum: 1, description: "-, fraction of the elastic stiffness added to the Jacobian (not the residual)"}
          contact: {enum: [penalty, multiplier], description: "roll no-penetration: a penalty on u.n (fem.solver.contact_penalty) or a multiplier per roll vertex solved with the velocity (u.n = 0 exactly, the multiplier the contact pressure)"}
          carry_order: {enum: [1, 2], description: "upwind order of carrying the stress and plastic density with the powder: 1 (cell values) or 2 (linear reconstruction, deferred correction)"}
          max_step_cuts: {type: integer, minimum: 0, maximum: 10, description: "3-D physical time: a step whose Newton iteration does not converge is rerun as up to 2^max_step_cuts substeps (0: never)"}
          cut_after_iterations: {type: integer, minimum: 1, maximum: 1000, description: "3-D physical time with max_step_cuts > 0: Newton iterations of the whole step before it is cut"}
          max_gap_courant: {$ref: "#/$defs/positive", maximum: 100, description: "-, largest physical-time Courant number at the gap, roll speed x fem.time.step / (gap / (inlet_ny - 1)), fem.time.mode periodic"}
      mesh:
        type: object
        additionalProperties: false
        properties:
          inlet_nx: {type: integer, minimum: 2, maximum: 1000}
          inlet_ny: {type: integer, minimum: 2, maximum: 1000}
          n_axial: {type: integer, minimum: 2, maximum: 2000}
          roll_grading: {type: number, exclusiveMinimum: 1, maximum: 1000, default: 8.0, description: "-, 2-D: roll-arc segment length at the entry / at the gap"}
          pattern: {enum: [union_jack, criss_cross], default: union_jack, description: "2-D: each mapped cell split into two triangles (alternating diagonals) or four at its centre"}
          velocity_element_3d: {enum: [P1, P1b, P2], default: P2, description: "3-D velocity finite element (freefem/fem/three_d): P2, P1b mini element, P1 (cheapest; overshoots to rho = 1 at the gap)"}
      outlet: {enum: [traction_free, roll_speed], default: traction_free, description: "2-D outlet at the narrowest gap: traction-free or u_z = omega R"}
      time:
        type: object
        additionalProperties: false
        properties:
          step: {$ref: "#/$defs/positive", description: "s"}
          screw_periods: {$ref: "#/$defs/positive"}
          spinup_step: {type: number, exclusiveMinimum: 0, maximum: 100, default: 2.0, description: "s, largest spin-up pseudo-time step"}
          spinup_cfl: {type: number, minimum: 0, maximum: 1000, default: 0.5, description: "-, spin-up local pseudo-time step = this x cell size / max(|u|, plug speed) (transport CFL number); 0 = uniform spinup_step"}
          record_mass_tolerance: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.01, description: "-, largest relative mass imbalance of a recorded step of a one-phase (steady) feed, or of a screw period (transient and recorded) of a periodic feed"}
          mode: {enum: [steady, periodic], default: periodic, description: "steady = spin-up steady state under the period-mean feed is the result; periodic = also the recorded physical-time run"}
          spinup_max_steps: {type: integer, minimum: 1, maximum: 100000, default: 200, description: "spin-up steps before the run counts as not steady"}
          settle_max_steps: {type: integer, minimum: 0, maximum: 1000000, default: 2000, description: "mode periodic, one-phase feed: physical-time steps (fem.time.step) after the spin-up until the steady state holds with the recorded scheme (0: skip)"}
          transient_settle_step: {type: number, minimum: 0, maximum: 100, default: 0.0, description: "s, mode periodic, feed with more than one distinct phase: physical-time step of a settling pass under the period-mean feed between the spin-up and the transient periods (0: none)"}
          transient_settle_hold_periods: {type: number, exclusiveMinimum: 0, maximum: 1000, default: 2.0, description: "screw periods over which that settling pass must meet the spin-up criteria on every step before it ends"}
          transient_settle_max_steps: {type: integer, minimum: 1, maximum: 100000, default: 200, description: "steps of that settling pass, at most (it ends earlier once the spin-up criteria hold in physical time; not reaching them is no error)"}
          max_transient_periods: {type: integer, minimum: 2, maximum: 10000, default: 30, description: "mode periodic, feed with more than one distinct phase: screw periods run with the periodic inlet after the spin-up, at most, until the gap series is periodic (then the record starts; not periodic: the stage refuses)"}
          periodic_tolerance: {type: number, exclusiveMinimum: 0, maximum: 1, default: 5.0e-3, description: "-, periodic once max over a period of |f_c(t_k) - f_c-1(t_k)| / mean |f_c| is below this for f = gap density and gap pressure (and the period's mass in = mass out within record_mass_tolerance)"}
          spinup_tolerance: {type: number, exclusiveMinimum: 0, maximum: 0.5, default: 1.0e-3, description: "-, relative mass imbalance that ends the spin-up"}
          prefill_nip: {type: boolean, default: true, description: "start the spin-up with the nip filled to the mass-balance density profile"}
          spinup_first_step: {type: number, exclusiveMinimum: 0, maximum: 100, default: 0.25, description: "s, 3-D: largest first spin-up pseudo-time step (the first step is spinup_step / 8, at most this)"}
          spinup_far_imbalance: {type: number, exclusiveMinimum: 0, maximum: 10, default: 0.01, description: "-, 3-D: mass imbalance above which the spin-up uses fem.solver.spinup_far_tolerance"}
      solver:
        type: object
        additionalProperties: false
        properties:
          tolerance: {type: number, exclusiveMinimum: 0, maximum: 0.1}
          max_iterations: {type: integer, minimum: 1, maximum: 10000}
          spinup_tolerance: {type: number, exclusiveMinimum: 0, maximum: 0.1, default: 1.0e-4, description: "-, nonlinear tolerance during the spin-up"}
          spinup_far_tolerance: {type: number, exclusiveMinimum: 0, maximum: 0.1, default: 1.0e-3, description: "-, 3-D: nonlinear tolerance of spin-up steps whose mass imbalance is above fem.time.spinup_far_imbalance"}
          frozen_matrix_contraction: {type: number, minimum: 0, maximum: 1, default: 0.9, description: "-, 3-D: a Picard map reuses the last factorised matrix while each map reduces the residual by at least this factor (0: refactorise every map)"}
          anderson_depth: {type: integer, minimum: 1, maximum: 50, default: 5, description: "Anderson-mixing history length"}
          anderson_damping: {type: number, exclusiveMinimum: 0, maximum: 1, default: 1.0, description: "-, Anderson mixing parameter"}
          rate_regularization: {type: number, exclusiveMinimum: 0, maximum: 10, default: 1.0e-3, description: "1/s, rigid-zone strain-rate regularisation"}
          slip_regularization: {type: number, exclusiveMinimum: 0, maximum: 1, default: 1.0e-3, description: "-, Coulomb regularisation velocity / roll surface speed"}
          contact_penalty: {type: number, exclusiveMinimum: 0, maximum: 1.0e+9, default: 1000.0, description: "-, roll and wall no-penetration penalty in units of (2 eta + dt K_t)/h"}
      output:
        type: object
        additionalProperties: false
        default: {}
        properties:
          vtk_every: {type: integer, minimum: 0, maximum: 100000, default: 10, description: "recorded steps between .vtu snapshots (0: none)"}
          spinup_vtk_every: {type: integer, minimum: 0, maximum: 100000, default: 0, description: "3-D: spin-up steps between vtk/spinup_NNNN.vtu snapshots (0: none)"}
          slip_threshold: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.95, description: "-, tau/(mu p_n) below which the contact sticks (signed: forward slip is not gross slip)"}

  materials:
    type: object
    additionalProperties: false
    default: {}
    description: materials stage (rules/materials.smk); DPC plots and the FreeFEM closed-die verification
    properties:
      plot_densities:
        type: array
        minItems: 1
        maxItems: 20
        items: {type: number, exclusiveMinimum: 0, maximum: 1}
        default: [0.3, 0.4, 0.5, 0.6, 0.7, 0.8]
        description: "-, relative densities at which the p-q yield surface is plotted (within the material's range)"
      die_check:
        type: object
        additionalProperties: false
        default: {}
        description: freefem/materials/die_compaction.edp closed-die case compared with workflow_scripts.materials.dpc
        properties:
          rho_start: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.30, description: "-, stress-free start density (>= material rho_min)"}
          rho_end: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.80, description: "-, final in-die density (<= material rho_max, > rho_start)"}
          steps: {type: integer, minimum: 1, maximum: 100000, default: 100, description: "-, logarithmic compaction increments"}
          nx: {type: integer, minimum: 1, maximum: 50, default: 2, description: "-, mesh cells across the block"}
          ny: {type: integer, minimum: 1, maximum: 50, default: 2, description: "-, mesh cells along the punch axis"}
          side: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.01, description: "m, block width and initial height"}
          newton_tolerance: {type: number, exclusiveMinimum: 0, maximum: 0.01, default: 1.0e-9, description: "-, equilibrium residual / internal-force norm"}
          max_iterations: {type: integer, minimum: 1, maximum: 1000, default: 30, description: "-, Newton iterations per step"}
          axial_tolerance: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.01, description: "-, max relative axial-stress difference FreeFEM vs Python"}
          ratio_tolerance: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.02, description: "-, max relative difference of the radial/axial ratio"}

  ribbon:
    type: object
    additionalProperties: false
    properties:
      slice_interval: {$ref: "#/$defs/positive", description: "s"}
      edge_offset: {$ref: "#/$defs/nonnegative", description: "m"}

  johanson:
    type: object
    additionalProperties: false
    description: Johanson (1965) rolling theory (analytical scene, FEM cross-check); workflow_scripts/johanson/theory.py
    properties:
      effective_friction_angle_deg: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 90,
                                     description: "deg, effective angle of internal friction delta_E (> atan(fem.friction_roll))"}
      die_curve: {enum: [rigid_plastic, elastoplastic], default: rigid_plastic,
                  description: "which closed-die curve of fem.material gives K and P_max(rho)"}
      die_curve_points: {type: integer, minimum: 8, maximum: 5000, default: 120,
                         description: "-, densities sampled on the elastoplastic die curve"}
      compressibility_window: {enum: [nip, gap], default: nip,
                               description: "nip: K fitted over [rho(nip angle), rho_gap]; gap: local slope at rho_gap"}
      profile_points: {type: integer, minimum: 3, maximum: 100000, default: 301,
                       description: "-, roll angles in the output profile"}
      sweep:
        type: object
        additionalProperties: false
        default: {}
        description: process-speed sweep (mass balance, feed rate proportional to screw speed)
        properties:
          screw_rpm_min: {type: number, exclusiveMinimum: 0, maximum: 10000, default: 12.0, description: "rpm"}
          screw_rpm_max: {type: number, exclusiveMinimum: 0, maximum: 10000, default: 96.0, description: "rpm"}
          points: {type: integer, minimum: 2, maximum: 1000, default: 29, description: "-, screw speeds per curve"}
          roll_rpm:
            type: array
            minItems: 1
            maxItems: 20
            items: {type: number, exclusiveMinimum: 0, maximum: 1000}
            default: [3.0, 6.0, 12.0]
            description: "rpm, roll speeds of the sweep (one curve each)"

  software:
    type: object
    additionalProperties: false
    default: {}
    description: >
      where LIGGGHTS and FreeFEM run (workflow_scripts/common/runtime.py, docs/cluster.md); does not
      change any result, so it is not part of the rerun triggers or of the sweep stage hashes
    properties:
      runtime: {enum: [host, podman], default: host,
                description: "host: the tools on PATH; podman: inside software.image (podman run --runtime runc)"}
      image: {type: string, pattern: "^[A-Za-z0-9][A-Za-z0-9._/:@-]*$", default: "localhost/rollsim:bookworm",
              description: "podman image of software.runtime podman (built by envs/build-images.sh)"}
      container:
        type: ["string", "null"]
        minLength: 1
        default: null
        description: >
          the rules' container: for snakemake --software-deployment-method apptainer (a local .sif path or
          docker://...); null = no container directive
      podman:
        type: object
        additionalProperties: false
        default: {}
        properties:
          executable: {type: string, minLength: 1, default: podman}
          oci_runtime: {type: ["string", "null"], default: runc, description: "podman --runtime (crun fails on Debian bookworm hosts like the reference one)"}
          ulimits:
            type: ["array", "null"]
            items: {type: string, pattern: "^[a-z]+=-?[0-9]+(:-?[0-9]+)?$"}
            default: null
            description: "podman --ulimit values; null = this process's nofile and nproc (nproc capped at 32768)"
          shm_size: {type: ["string", "null"], pattern: "^[0-9]+[bkmg]?$", default: "1g", description: "podman --shm-size (OpenMPI shared memory)"}
          extra_args:
            type: array
            items: {type: string}
            default: []
            description: "further podman run arguments, before the image name"
