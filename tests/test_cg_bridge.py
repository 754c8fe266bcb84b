"""The bridge stages end to end on a synthetic DEM output with a known velocity history.

Particles are placed at random in the slab / profile region at every snapshot, all moving with the
spatially uniform velocity
    v(t) = (a sin 2πt/T_S, a cos 2πt/T_S, U + A cos(2πt/T_S + φ0)).
A uniform field is recovered exactly by the CG (Eq. 8 is a weighted mean of equal values), Keys
reproduces constants, so every phase of the inlet file must equal U + A cos(2π t*/T_S + φ0) to
round-off when T_S/Δt is an integer: this checks the time mapping, the phase origin (t* = 0 at
whole multiples of T_S), the Eq. 11 bookkeeping and the file layout at once. With a non-integer
T_S/Δt the phases are interpolated linearly in time, whose error is bounded by
A (2π Δt/T_S)² / 8 (linear interpolation of a cosine).
"""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.bridge import coarse_grain as bridge_coarse_grain
from workflow_scripts.bridge import phase_average as bridge_phase_average
from workflow_scripts.bridge import profile as bridge_profile
from workflow_scripts.bridge import regrid as bridge_regrid
from workflow_scripts.bridge import steady_state as bridge_steady_state
from workflow_scripts.bridge.cg import cg_width
from workflow_scripts.common.atomic import read_npz
from workflow_scripts.common.config import deep_merge, load_config
from workflow_scripts.common.validation import ConfigError, particle_radius_range
from workflow_scripts.dem.dump import write_dump
from workflow_scripts.feed.inlet_field import fem_inlet_nodes, read_inlet_velocity

U, A, PHI0, A_XY = 0.008, 0.004, 0.7, 0.003     # m/s, m/s, rad, m/s
DT_STEP = 1e-5                                   # s, synthetic LIGGGHTS timestep


# the base config's (paper-like) steady-state rules, whatever the ci scene relaxes
STEADY_RULES = {"tolerance": 0.1, "smoothing_turns": 1, "reference_window_turns": 3, "hold_turns": 1,
                "phase_origin": "absolute"}


def synthetic_cfg(screw_rpm, turns=2, dimension=3, **extra):
    # the paper's Eq. 10 grid (the ci scene's own full-section grid is tested in test_inlet_coupling.py)
    over = {"operation": {"screw_rpm": screw_rpm},
            "coarse_graining": {"turns": turns, "grid": "eq10", "side": 0.045, "wall_correction": "none"},
            "steady_state": STEADY_RULES,
            # these tests check the recovered velocity history: the CG-velocity coupling (the flux
            # coupling's synthetic checks are in test_inlet_coupling.py)
            "regrid": {"coupling": "velocity"},
            # nominal DEM phases consistent with the synthetic record (checked by the config rules)
            "dem": {"phases": {"loading_time": 0.05, "transient_time": 0.45, "steady_turns": turns + 1}},
            "fem": {"dimension": dimension, "mesh": {"inlet_nx": 13, "inlet_ny": 11}}}
    return deep_merge(load_config("ci"), deep_merge(over, extra))


def velocity(t, period):
    w = 2 * np.pi * t / period
    return np.array([A_XY * np.sin(w), A_XY * np.cos(w), U + A * np.cos(w + PHI0)])


def make_dem_output(root: Path, cfg, t_end, ramp_end=0.6, slab_from=None, slab_to=None, profile_every=3, n=900,
                    seed=11, field=None):
    """Write throughput.csv, run.json, slab/ (one file per snapshot) and profile/ (one file).

    ``field(t, x, y) -> (vx, vy, vz)`` sets particle velocities (default: the uniform history above).
    """
    rng = np.random.default_rng(seed)
    period = 60.0 / cfg["operation"]["screw_rpm"]
    dt = cfg["dem"]["output_interval"]
    st = cfg["geometry"]["stations"]
    width = cg_width(cfg)
    r_min, r_max = particle_radius_range(cfg)
    times = np.arange(1, int(round(t_end / dt)) + 1) * dt
    rows = [pd.DataFrame({"time": times, "station": name, "z": float(st[name]),
                          "volume": 1e-8 * np.clip(times / ramp_end, 0, 1)
                          * (1 + 0.5 * np.cos(2 * np.pi * times / period)) * (1 + 0.03 * rng.standard_normal(times.size)),
                          "count": 1, "mean_vz": U}) for name in ("z0", "z1", "z2", "z3", "z4")]
    root.mkdir(parents=True, exist_ok=True)
    pd.concat(rows).to_csv(root / "throughput.csv", index=False)
    (root / "run.json").write_text(json.dumps({"timestep": DT_STEP, "output_interval": dt,
                                               "screw_period": period}))

    def particles(k, z_lo, z_hi, count, t):
        radius = rng.uniform(r_min, r_max, count)
        cols = {"id": np.arange(1, count + 1), "type": np.ones(count, int),
                "x": rng.uniform(-0.03, 0.03, count), "y": rng.uniform(-0.03, 0.03, count),
                "z": rng.uniform(z_lo, z_hi, count)}
        if field is None:
            v = [np.full(count, c) for c in velocity(t, period)]
        else:
            v = field(t, cols["x"], cols["y"])
        cols.update(vx=v[0], vy=v[1], vz=v[2], radius=radius, mass=1560 * 4 / 3 * np.pi * radius**3)
        return cols

    box = np.array([[-0.03, 0.03], [-0.03, 0.03], [0.0, 0.25]])
    z1 = float(st["z1"])
    half = width + r_max
    start = int(round((slab_from if slab_from is not None else 0.0) / dt))
    stop = len(times) if slab_to is None else int(round(slab_to / dt))
    for k in range(start, stop + 1):
        t = k * dt
        step = int(round(t / DT_STEP))
        write_dump(root / "slab" / f"slab.{step}.dump", [(step, box, particles(k, z1 - half, z1 + half, n, t))])
    prof = []
    for k in range(start, stop + 1, profile_every):
        t = k * dt
        prof.append((int(round(t / DT_STEP)), box,
                     particles(k, float(st["z0"]) - half, float(st["z2"]) + half, 3 * n, t)))
    write_dump(root / "profile" / "profile.dump", prof)
    return period


def run_bridge(tmp_path, cfg, **kw):
    dem = tmp_path / "dem"
    out = tmp_path / "bridge"
    out.mkdir(parents=True, exist_ok=True)
    period = make_dem_output(dem, cfg, **kw)
    steady = bridge_steady_state.run(cfg, dem / "throughput.csv", dem / "run.json", out / "steady_state.json",
                                     out / "steady_state.csv", out / "steady_state.png")
    bridge_coarse_grain.run(cfg, dem / "slab", dem / "run.json", out / "steady_state.json", out / "cg.npz")
    bridge_phase_average.run(out / "cg.npz", out / "avg.npz", out / "vtk", out / "fig8.png")
    bridge_profile.run(cfg, dem / "profile", dem / "run.json", out / "steady_state.json", out / "fig9.csv",
                       out / "fig10.csv", out / "fig9.png", out / "fig10.png")
    md = bridge_regrid.run(cfg, out / "avg.npz", out / "steady_state.json", out / "inlet.txt", out / "fig13.png")
    return period, steady, md, out


def test_integer_phases_recover_the_velocity_history_exactly(tmp_path):
    cfg = synthetic_cfg(screw_rpm=240)            # T_S = 0.25 s = 25 Δt
    # 1000 particles in the ci slab (D = 5 mm): ~10 expected within D of a node, so an empty node
    # is rare (e^-10 per snapshot); the seed is fixed, so the test is deterministic anyway
    n = 1000
    period, steady, md, out = run_bridge(tmp_path, cfg, t_end=1.6, slab_from=0.7, slab_to=1.3, n=n)
    t0 = steady["t_record_start"]
    assert abs(t0 / period - round(t0 / period)) < 1e-9 and t0 >= steady["t_steady"]
    nodes, times, vz, p = read_inlet_velocity(out / "inlet.txt")
    assert p == pytest.approx(period) and len(times) == 25
    assert np.allclose(nodes, fem_inlet_nodes(cfg))
    want = U + A * np.cos(2 * np.pi * times / period + PHI0)
    # uniform field + exact CG + Keys constant reproduction: only the text precision of the
    # synthetic dumps (10 significant digits, relative 5e-10) remains -> rtol 1e-9
    np.testing.assert_allclose(vz, np.repeat(want[:, None], vz.shape[1], axis=1), rtol=1e-9, atol=0)
    avg, meta = read_npz(out / "avg.npz")
    assert meta["phase_sampling"] == "exact" and not avg["mask"].any()
    assert np.all(avg["count"] >= 1) and avg["count"].mean() > 1.99
    # Fig. 10 data: plane-mean v_x(t) = a sin(2πt/T_S) exactly (uniform field)
    planes = pd.read_csv(out / "fig10.csv")
    np.testing.assert_allclose(planes["vx"], A_XY * np.sin(2 * np.pi * planes["time"] / period), rtol=0,
                               atol=1e-9 * A_XY)
    assert set(planes["station"]) == {"z0", "z1", "z2"}
    # Fig. 9 data: the pooled mass-weighted mean v_z(z) is a mass-weighted time mean of the sampled
    # v_z(t); the bin mass per snapshot (~700 random particles) fluctuates by ~4 %, so it differs
    # from the plain time mean by a few % of A at most: tolerance 0.05 A. In-plane velocity is
    # uniform, so its radial/azimuthal means over particles spread around the axis are ~0 (< 0.1 a).
    prof = pd.read_csv(out / "fig9.csv")
    t_prof = np.unique(planes["time"])
    np.testing.assert_allclose(prof["v_z"], np.mean(U + A * np.cos(2 * np.pi * t_prof / period + PHI0)),
                               rtol=0, atol=0.05 * A)
    assert np.abs(prof[["v_r", "v_theta"]].to_numpy()).max() < 0.1 * A_XY
    # VTK time series for ParaView: one file per phase, readable, with the same v_z
    import meshio
    mesh = meshio.read(out / "vtk" / "phase_0003.vtu")
    np.testing.assert_allclose(mesh.point_data["vz"], want[3], rtol=1e-9)
    assert (out / "vtk" / "phase_average.pvd").read_text().count("<DataSet") == 25
    # the metadata carry the DEM solid fraction next to the FEM inlet density (docs/method.md §6)
    side = json.loads((out / "inlet.json").read_text())
    assert side["source"] == "dem" and side["policy"] == "nearest_valid"
    assert side["fem_inlet_relative_density"] == 0.3
    # CG solid fraction of uniformly random particles = number density x mean particle volume
    # (E[Σ V_j φ] = n E[V] ∫φ); statistical error of the grid-and-phase mean is well under 3 %
    r_min, r_max = particle_radius_range(cfg)
    mean_volume = 4 / 3 * np.pi * (r_max**4 - r_min**4) / (4 * (r_max - r_min))
    slab_volume = 0.06 * 0.06 * 2 * (cg_width(cfg) + r_max)
    expected = n * mean_volume / slab_volume
    assert side["dem_inlet_solid_fraction_mean"] == pytest.approx(expected, rel=0.03)
    # solid flux through the CG square = ν ⟨v_z⟩ area; the phase mean of v_z is U exactly (whole turn)
    g = meta["grid"]
    area = g["nx"] * g["dx"] * g["ny"] * g["dy"]
    assert side["cg_solid_flux_z1"] == pytest.approx(expected * U * area, rel=0.03)
    assert side["n_outside"] > 0          # the FEM inlet (side w) is larger than the CG square (side l)


def test_non_integer_phases_are_interpolated_within_bound(tmp_path):
    # T_S = 0.26087 s = 26.09 Δt -> 26 phases; plane-strain FEM inlet (a line of nodes at x = 0)
    cfg = synthetic_cfg(screw_rpm=230, dimension=2)
    period, steady, md, out = run_bridge(tmp_path, cfg, t_end=1.7, slab_from=0.7, slab_to=1.4, n=300)
    avg, meta = read_npz(out / "avg.npz")
    assert meta["phase_sampling"] == "linear-in-time" and meta["n_phases"] == 26
    nodes, times, vz, _ = read_inlet_velocity(out / "inlet.txt")
    assert nodes.shape == (11, 2) and np.all(nodes[:, 0] == 0.0)
    np.testing.assert_allclose(np.diff(times), period / 26, rtol=1e-12)
    # the plane-strain inlet is the flow per roll width (inlet.plane_strain_inlet_velocity): a field
    # uniform across x becomes (W / w_R) v_z, so the 2-D mass balance is the 3-D one
    scale = cfg["geometry"]["chamber"]["side"] / cfg["geometry"]["rolls"]["width"]
    want = scale * (U + A * np.cos(2 * np.pi * times / period + PHI0))
    bound = scale * A * (2 * np.pi * 0.01 / period) ** 2 / 8          # linear interpolation of a cosine
    err = np.abs(vz - want[:, None]).max()
    assert err <= bound * 1.001 and bound < 0.2 * scale * A


def test_eq10_violation_refused_before_work(tmp_path):
    cfg = synthetic_cfg(screw_rpm=240, coarse_graining={"width_over_radius": 0.5})  # D < dx
    dem = tmp_path / "dem"
    make_dem_output(dem, cfg, t_end=1.0, slab_from=0.95, n=10)
    steady = {"t_record_start": 0.5, "t_record_end": 1.0}
    with pytest.raises(ConfigError, match="Eq. 10"):
        bridge_coarse_grain.coarse_grain_stream(cfg, dem / "slab", dem / "run.json", steady)


def test_eq10_checked_against_particles_in_the_data(tmp_path):
    cfg = synthetic_cfg(screw_rpm=240)
    # a data set with particles far larger than the config allows: w/2 - l/2 - r_max < D
    big = deep_merge(cfg, {"dem": {"particle": {"radius": 0.0035}}})
    dem = tmp_path / "dem"
    make_dem_output(dem, big, t_end=0.3, slab_from=0.0, n=20)
    steady = {"t_record_start": 0.0, "t_record_end": 0.25}
    with pytest.raises(ConfigError, match="largest particle radius in the slab data"):
        bridge_coarse_grain.coarse_grain_stream(cfg, dem / "slab", dem / "run.json", steady)


def test_missing_snapshot_in_window_refused(tmp_path):
    cfg = synthetic_cfg(screw_rpm=240)
    dem = tmp_path / "dem"
    make_dem_output(dem, cfg, t_end=0.6, slab_from=0.0, n=10)
    victim = sorted((dem / "slab").iterdir())[5]
    victim.unlink()
    with pytest.raises(FileNotFoundError, match="slab snapshots missing"):
        bridge_coarse_grain.coarse_grain_stream(cfg, dem / "slab", dem / "run.json",
                                                {"t_record_start": 0.0, "t_record_end": 0.5})


def test_empty_region_stays_masked_through_phase_average(tmp_path):
    """Nodes no particle ever reaches are NaN + masked after CG and after Eq. 11, never 0."""
    cfg = synthetic_cfg(screw_rpm=240)
    dem = tmp_path / "dem"
    make_dem_output(dem, cfg, t_end=0.6, slab_from=0.0, n=400)
    # remove all particles with x > 0.01 from every snapshot
    from workflow_scripts.dem.dump import read_dump
    for f in (dem / "slab").iterdir():
        (s,) = read_dump(f)
        keep = s["x"] < 0.01
        write_dump(f, [(s.step, s.box, {c: v[keep] for c, v in s.columns.items()})])
    arrays, meta = bridge_coarse_grain.coarse_grain_stream(cfg, dem / "slab", dem / "run.json",
                                                           {"t_record_start": 0.0, "t_record_end": 0.5})
    again, meta_again = bridge_coarse_grain.coarse_grain_stream(cfg, dem / "slab", dem / "run.json",
                                                                {"t_record_start": 0.0, "t_record_end": 0.5})
    assert meta_again == meta and all(np.array_equal(arrays[k], again[k], equal_nan=True) for k in arrays)
    far = arrays["x"] > 0.01 + cg_width(cfg)
    assert arrays["mask"][:, :, far].all()
    assert np.isnan(arrays["velocity"][:, :, :, far]).all()
    meta.update(turns=2)
    out, m = bridge_phase_average.average(arrays, meta)
    assert out["mask"][:, :, far].all() and np.isnan(out["velocity"][:, 2][:, :, far]).all()
    assert np.isfinite(out["velocity"][~np.broadcast_to(out["mask"][:, None], out["velocity"].shape)]).all()


BRIDGE_RULES = ["bridge_steady_state", "bridge_coarse_grain", "bridge_phase_average", "bridge_profile",
                "bridge_regrid"]


@pytest.mark.tool
def test_bridge_rules_through_snakemake(tmp_path):
    """The five bridge rules run through the real Snakefile on a synthetic DEM output; the inlet
    file they hand over carries the exact phase history (same reasoning as the first test)."""
    from rule_harness import run_rule

    overrides = {"operation": {"screw_rpm": 240}, "coarse_graining": {"turns": 2}, "steady_state": STEADY_RULES,
                 "regrid": {"coupling": "velocity"},
                 "dem": {"phases": {"loading_time": 0.05, "transient_time": 0.45, "steady_turns": 3}}, "fem": {"dimension": 3, "mesh": {"inlet_nx": 13, "inlet_ny": 11}}}
    cfg = deep_merge(load_config("ci"), overrides)
    scene = cfg["scene"]
    period = make_dem_output(tmp_path / "synthetic_dem", cfg, t_end=1.6, slab_from=0.7, slab_to=1.3, n=800)
    results = f"results/{scene}"
    run_rule([f"{results}/bridge/inlet_velocity_dem.txt", f"{results}/bridge/fig9_mean_velocity_z.png",
              f"{results}/bridge/fig10_vx_time.png", f"{results}/bridge/steady_state.png"],
             tmp_path, scene="ci", overrides=overrides,
             fixtures={f"{results}/dem": tmp_path / "synthetic_dem"},
             allowed_rules=BRIDGE_RULES)
    nodes, times, vz, p = read_inlet_velocity(tmp_path / results / "bridge" / "inlet_velocity_dem.txt")
    want = U + A * np.cos(2 * np.pi * times / period + PHI0)
    np.testing.assert_allclose(vz, np.repeat(want[:, None], vz.shape[1], axis=1), rtol=1e-9, atol=0)
    for rule in ("bridge_steady_state", "bridge_coarse_grain", "bridge_regrid"):
        assert (tmp_path / results / "benchmarks" / f"{rule}.tsv").exists()
    for png in ("steady_state", "fig8_vz_phases", "fig9_mean_velocity_z", "fig10_vx_time", "fig13_inlet_regrid"):
        assert (tmp_path / results / "bridge" / f"{png}.png").stat().st_size > 5000
    # a changed regrid policy invalidates the regrid only, not the coarse graining before it
    from rule_harness import run_snakemake
    plan = run_snakemake(tmp_path, [f"{results}/bridge/inlet_velocity_dem.txt"], scene="ci",
                         overrides=deep_merge(overrides, {"regrid": {"outside_policy": "zero"}}),
                         extra=["-n", "--quiet", "rules", "--allowed-rules", *BRIDGE_RULES])
    out = plan.stdout + plan.stderr
    table = out.split("Job stats:")[1].split("total")[0]          # the planned jobs, one per line
    planned = {ln.split()[0] for ln in table.splitlines() if ln.strip().startswith("bridge_")}
    assert planned == {"bridge_regrid"}, out


def test_cylindrical_components_sign_convention():
    from workflow_scripts.bridge.screw_average import cylindrical_components
    # rigid rotation about -z (clockwise seen from +z, the paper's screw): v = ω ẑ' × r with ω_z < 0
    x, y = np.array([0.01, 0.0, -0.02]), np.array([0.0, 0.01, 0.005])
    w = -3.0
    vx, vy = -w * y, w * x
    v_r, v_t = cylindrical_components(vx, vy, x, y)            # Eq. 12 as printed (rotation_sign -1)
    np.testing.assert_allclose(v_r, 0.0, atol=1e-15)
    np.testing.assert_allclose(v_t, abs(w) * np.hypot(x, y), rtol=1e-14)   # concurrent -> positive
    v_r, v_t = cylindrical_components(-vx, -vy, x, y, rotation_sign=1)     # screw about +z, same speed
    np.testing.assert_allclose(v_t, abs(w) * np.hypot(x, y), rtol=1e-14)
    assert np.isnan(cylindrical_components(np.ones(1), np.ones(1), np.zeros(1), np.zeros(1))[0]).all()


def test_run_info_phase_zero_angle():
    from workflow_scripts.bridge.run_record import run_info
    cfg = synthetic_cfg(screw_rpm=48)
    w = 2 * np.pi * 48 / 60
    wl, t_tr = 0.25 * w, 10.0
    info = run_info({"timestep": 5e-6, "output_interval": 0.01, "screw_period": 1.25,
                     "omega": {"screw": w, "screw_loading": wl}, "phase_start_times": {"transient": t_tr}}, cfg)
    angle = lambda t: w * (t - t_tr) + wl * t_tr                      # the DEM's convention
    for k in (9, 17, 20):
        d = np.mod(angle(k * 1.25) - info.screw_angle_at_phase_zero, 2 * np.pi)
        assert min(d, 2 * np.pi - d) < 1e-9            # the same screw angle at every t = k T_S
    assert info.rotation_sign == 1
    with pytest.raises(ValueError, match="screw period"):
        run_info({"timestep": 5e-6, "screw_period": 1.0}, cfg)


def test_slab_thinner_than_the_kernel_is_refused(tmp_path):
    cfg = synthetic_cfg(screw_rpm=240)
    dem = tmp_path / "dem"
    make_dem_output(dem, cfg, t_end=0.6, slab_from=0.0, n=10)
    run = json.loads((dem / "run.json").read_text())
    z1, width = cfg["geometry"]["stations"]["z1"], cg_width(cfg)
    run["slab_z_range"] = [z1 - 0.5 * width, z1 + 0.5 * width]     # a DEM run made with a smaller D
    (dem / "run.json").write_text(json.dumps(run))
    with pytest.raises(ValueError, match="needs every particle"):
        bridge_coarse_grain.coarse_grain_stream(cfg, dem / "slab", dem / "run.json",
                                                {"t_record_start": 0.0, "t_record_end": 0.5})


def _fringe_field(n=21, side=0.04, y_fringe=0.01):
    """CG grid with dense powder (solid fraction 0.4, v_z 1 cm/s) below y_fringe and a loose, fast
    fringe (solid fraction 0.03, v_z 10 cm/s) above it, as at the free surface of the demo feed."""
    x = y = np.linspace(-side / 2, side / 2, n)
    loose = np.broadcast_to(y[:, None] >= y_fringe, (n, n))
    avg = {"x": x, "y": y, "mask": np.zeros((1, n, n), bool),
           "solid_fraction": np.where(loose, 0.03, 0.4)[None],
           "velocity_z": np.where(loose, 0.10, 0.01)[None]}
    return avg, loose


def test_min_solid_fraction_zero_keeps_the_cg_mask():
    avg, _ = _fringe_field()
    avg["mask"][0, 0, :3] = True
    assert np.array_equal(bridge_regrid.source_mask(avg, 0.0), avg["mask"])


def test_min_solid_fraction_masks_a_loose_fringe():
    """With the threshold the loose fringe follows the outside policy: nearest_valid fills it from
    the dense powder (1 cm/s everywhere; Keys reproduces a constant exactly), so a target in or above
    the fringe no longer sees the 10 cm/s of a few loose particles."""
    from workflow_scripts.bridge.keys import regrid

    avg, loose = _fringe_field()
    mask = bridge_regrid.source_mask(avg, 0.15)
    assert np.array_equal(mask[0], loose)
    targets = np.array([[0.0, 0.015], [0.012, 0.03], [-0.01, -0.01]])   # fringe, above the square, dense
    filled, info = regrid(avg["velocity_z"], mask, avg["x"], avg["y"], targets, "nearest_valid")
    np.testing.assert_allclose(filled[0], 0.01, rtol=0, atol=1e-12)
    assert info["masked_source_nodes"] == [int(loose.sum())]
    raw, _ = regrid(avg["velocity_z"], avg["mask"], avg["x"], avg["y"], targets, "nearest_valid")
    assert raw[0, 0] > 0.09 and raw[0, 1] > 0.09
