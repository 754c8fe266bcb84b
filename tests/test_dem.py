"""DEM feeder: parameters, input rendering, pre-fill, bookkeeping (pure), and real LIGGGHTS runs.

The LIGGGHTS runs use the ci scene cut short (end time below the full run) so that the whole
module stays near one and a half minutes of CPU; every run is real.
"""
import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial import cKDTree

from workflow_scripts.common.config import REPO_ROOT, deep_merge, load_config
from workflow_scripts.common.validation import ConfigError, validate_config
from workflow_scripts.dem import inputs as DI
from workflow_scripts.dem import publish as DP
from workflow_scripts.dem import run as DR
from workflow_scripts.geometry import machine as G

# short ci runs: 0.02 s loading, transient from 0.02 s, stop at END_TIME
SHORT = {"dem": {"phases": {"loading_time": 0.02, "transient_time": 0.1}, "restart_every": 5}}
END_TIME = 0.4   # s
SHORT_END = 0.2  # s


def ci_config(extra=None):
    return validate_config(deep_merge(load_config("ci"), deep_merge(SHORT, extra or {})))


def geometry_info(cfg, tmp):
    G.write_geometry(cfg, tmp)
    return json.loads((Path(tmp) / "geometry.json").read_text())


# ------------------------------------------------------------------------------ pure parts
def test_rayleigh_timestep_value():
    # docs/method.md §2 numbers: r_min = 0.81 mm, rho = 1560, E = 1e10, nu = 0.3 -> 1.75e-6 s
    assert DI.rayleigh_timestep(0.81e-3, 1560.0, 1e10, 0.3) == pytest.approx(1.751e-6, rel=1e-3)
    # dt_R scales like r sqrt(rho / E)
    assert DI.rayleigh_timestep(1.62e-3, 1560.0, 2.5e9, 0.3) == pytest.approx(4 * 1.751e-6, rel=1e-3)


def test_rayleigh_refusal(tmp_path):
    cfg = load_config("ci")
    info = geometry_info(cfg, tmp_path)
    dt_r = DI.rayleigh_timestep(0.0018, 1560.0, 5e6, 0.3)
    bad = deep_merge(cfg, {"dem": {"timestep": 0.5 * dt_r}})       # 0.5 dt_R > 0.2 dt_R
    with pytest.raises(DI.DemConfigError, match=r"dem.timestep .* exceeds .*Rayleigh"):
        DI.dem_parameters(bad, info)
    with pytest.raises(ConfigError, match="dem.timestep"):
        validate_config(bad)
    # Table 2's own dt (5e-6 s) exceeds the Rayleigh limit of Table 2's particles
    with pytest.raises(ConfigError, match="dem.timestep"):
        validate_config(deep_merge(load_config("paper"), {"dem": {"timestep": 5e-6}}))


def test_radius_classes_are_discrete_uniform():
    r = DI.radius_classes(1e-3, 0.1, 5)
    assert r.min() == pytest.approx(0.9e-3) and r.max() == pytest.approx(1.1e-3)
    assert r.mean() == pytest.approx(1e-3)                           # equal number weights
    assert np.allclose(np.diff(r), np.diff(r)[0])


def test_seeds_are_distinct_primes():
    seeds = DI.derived_seeds(15485863)
    liggghts = [seeds[k] for k in ("templates", "distribution", "insertion")]
    assert len(set(liggghts)) == 3
    for s in liggghts:
        assert s > 10000 and all(s % k for k in range(2, int(math.isqrt(s)) + 1))


@pytest.mark.parametrize("scene", ["ci", "demo", "paper"])
def test_input_renders_for_every_scene(scene, tmp_path):
    cfg = validate_config(load_config(scene))
    p = DI.dem_parameters(cfg, geometry_info(cfg, tmp_path))
    paths = {c: f"{c}.stl" for c in G.COMPONENTS} | {"outlet": "outlet.stl", "restart": "restart",
                                                     "slab": "slab", "profile": "profile"}
    for start in (0, p["step_loading_end"], p["step_transient_end"]):
        restart = None if start == 0 else f"restart/restart.{start}.bin"
        text = DI.render_input(cfg, p, paths, start, restart_file=restart, data_file="prefill.data")
        # every $ left is a LIGGGHTS ${variable} that the input defines (Template fields are gone)
        for name in re.findall(r"\$\{(\w+)\}", text):
            assert f"variable {name} " in text, name
        assert not re.search(r"\$(?!\{)", text)
        assert text.count("run ") >= 1 and text.rstrip().endswith(f"restart.{p['step_end']}.bin")
        # the phases that remain are all there, in order
        assert ("unfix plug" in text) == (start < p["step_loading_end"])
        assert ("dump slab" in text)
    if scene == "paper":
        # Table 2 exactly: E, nu, restitution, friction, rolling friction, density, radius
        assert "youngsModulus peratomtype 10000000000.0 180000000000.0" in text
        assert "coefficientRestitution peratomtypepair 2 0.83 0.8 0.8 0.8" in text
        assert "coefficientFriction peratomtypepair 2 0.53 0.2 0.2 0.2" in text
        assert "coefficientRollingFriction peratomtypepair 2 0.25 0.1 0.1 0.1" in text
        assert p["r_mean"] == pytest.approx(0.0009) and p["output_interval"] == pytest.approx(0.01)
        assert p["dt"] <= 0.2 * p["rayleigh_timestep"]


def test_prefill_has_no_overlaps_and_stays_inside(tmp_path):
    cfg = ci_config()
    p = DI.dem_parameters(cfg, geometry_info(cfg, tmp_path))
    pos, radii = DI.prefill_particles(cfg, p)
    assert len(pos) > 500
    # particle-particle: every kept candidate clears the earlier ones by r_i + r_j (sequential
    # addition), so no pair overlaps, whatever the radii
    pairs = cKDTree(pos).query_pairs(2 * p["r_max"], output_type="ndarray")
    dist = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    assert np.all(dist >= radii[pairs[:, 0]] + radii[pairs[:, 1]])
    # the flight (screw angle 0): the flight face is a helicoid whose normal makes the helix angle
    # atan(p / (2 pi rho)) with z, steepest at small rho; a sphere of radius r at rho reaches the
    # face no lower than rho - r, so its centre must lie t/2 + r / cos(angle at rho - r) axially
    # from a flight mid-surface
    s = cfg["geometry"]["screw"]
    t, pitch, rs, rf = s["flight_thickness"], s["pitch"], s["shaft_diameter"] / 2, s["flight_diameter"] / 2
    rho_all = np.hypot(pos[:, 0], pos[:, 1])
    in_barrel = pos[:, 2] < cfg["geometry"]["stations"]["z1"]
    phase = (pos[:, 2] - (cfg["geometry"]["stations"]["z1"] - t / 2)) / pitch - np.arctan2(pos[:, 1], pos[:, 0]) / (2 * np.pi)
    axial = np.abs(phase - np.round(phase)) * pitch
    cos_reach = np.cos(np.arctan(pitch / (2 * np.pi * np.maximum(rs, rho_all - radii))))
    under_flight = in_barrel & (rho_all < rf + radii)
    assert np.all(axial[under_flight] >= t / 2 + radii[under_flight] / cos_reach[under_flight])
    # walls: barrel particles clear the casing and the shaft by their radius
    g = cfg["geometry"]
    rho = np.hypot(pos[:, 0], pos[:, 1])
    barrel = pos[:, 2] < g["stations"]["z1"]
    assert np.all(rho[barrel] + radii[barrel] <= g["casing"]["radius"])
    assert np.all(rho[barrel] - radii[barrel] >= g["screw"]["shaft_diameter"] / 2)
    # nothing in the rolls, nothing past the nip (the plug closes the gap during loading)
    R = g["rolls"]["diameter"] / 2
    for yc in (R + p["gap"] / 2, -(R + p["gap"] / 2)):
        assert np.all(np.hypot(pos[:, 1] - yc, pos[:, 2] - g["rolls"]["center_z"]) >= R + radii)
    assert np.all(pos[:, 2] + radii <= g["rolls"]["center_z"])
    # same config + seed -> same particles
    pos2, radii2 = DI.prefill_particles(cfg, p)
    assert np.array_equal(pos, pos2) and np.array_equal(radii, radii2)


def test_machine_volume_matches_the_analytic_channel(tmp_path):
    # Screw channel at clearance 0: barrel annulus minus a helical flight of axial thickness t.
    # Averaged over the screw angle the flight occupies the fraction t/p of every axial line
    # through r_s < rho < r_f, for any screw length, so
    #   V = pi (R_C^2 - r_s^2) L - pi (r_f^2 - r_s^2) L t / p   (exact).
    # The grid count errs by O(cell) over the walls: cell r_min/4 = 0.45 mm against a 12.8 mm
    # annulus; the errors of opposite faces largely cancel, 1 % is a safe bound.
    cfg = ci_config()
    p = DI.dem_parameters(cfg, geometry_info(cfg, tmp_path))
    g = cfg["geometry"]
    rc, rs, rf = g["casing"]["radius"], g["screw"]["shaft_diameter"] / 2, g["screw"]["flight_diameter"] / 2
    length, t, pitch = g["screw"]["length"], g["screw"]["flight_thickness"], g["screw"]["pitch"]
    exact = math.pi * (rc ** 2 - rs ** 2) * length - math.pi * (rf ** 2 - rs ** 2) * length * t / pitch
    vol = DI.machine_volumes(cfg, p["gap"], cell=p["r_min"] / 4)
    assert vol["channel"] == pytest.approx(exact, rel=0.01)
    # the chamber is bounded by its w x w section and z1..z4: strictly less than that box
    w = g["chamber"]["side"]
    assert 0 < vol["chamber"] < w * w * (g["rolls"]["center_z"] - g["stations"]["z1"])


def test_prefill_is_near_the_running_packing(tmp_path):
    # docs/method.md §10 / the demo transient: the fcc-only pre-fill reached solid fraction 0.17 in the
    # screw channel against ~0.43 in a running screw, and the machine then took seconds to fill.
    # The helical-lattice pre-fill must stay well above the old one (>= 0.28 in the channel;
    # 3 rings x 3 rows per channel section give ~0.30) and below random close packing (0.64).
    cfg = ci_config()
    p = DI.dem_parameters(cfg, geometry_info(cfg, tmp_path))
    pos, radii = DI.prefill_particles(cfg, p)
    frac = DI.prefill_solid_fraction(cfg, p["gap"], pos, radii, cell=p["r_min"] / 4)
    assert 0.28 <= frac["channel"] < 0.64 and 0.30 <= frac["chamber"] < 0.64
    assert min(frac["channel"], frac["chamber"]) <= frac["machine"] <= max(frac["channel"], frac["chamber"])


def test_throughput_table_is_an_exact_balance():
    # Two particles cross z0 and z1 forwards, one crosses z0 backwards, one leaves through the outlet
    stations = {"z0": 0.12, "z1": 0.15, "z2": 0.165, "z3": 0.1875, "z4": 0.21}
    m, rho = 2.0e-6, 1000.0
    rows = []
    # positions per record (after each interval), 3 particles + removal bookkeeping
    traj = [[0.11, 0.14, 0.205], [0.125, 0.155, 0.215], [0.115, 0.16, 0.3]]
    removed = [0, 0, 1]
    for k, zs in enumerate(traj):
        zs = np.array(zs)
        alive = zs < 0.25
        row = [320 * (k + 1), 0.01 * (k + 1)]
        for name in DI.STATIONS:
            down = (zs > stations[name]) & alive
            row += [m * down.sum(), down.sum(), 0.0, 0.0]
        row += [alive.sum(), alive.sum(), 3, removed[k], m * removed[k], 0.0, 0.1]
        rows.append(row)
    rec = np.array(rows, float)
    z0 = np.array([0.11, 0.14, 0.205])
    m0 = np.array([m * (z0 > stations[s]).sum() for s in DI.STATIONS])
    n0 = np.array([(z0 > stations[s]).sum() for s in DI.STATIONS], float)
    tab = DP.throughput_table(rec, rho, stations, m0, n0)
    net = tab.pivot(index="time", columns="station", values="count")[list(DI.STATIONS)]
    assert net.loc[0.01].tolist() == [0, 0, 0, 0, 0]                # nothing moved
    # interval 2: particle 1 crosses z0 (+1), particle 2 crosses z1 (+1), particle 3 crosses z4 (+1)
    assert net.loc[0.02].tolist() == [1, 1, 0, 0, 1]
    # interval 3: particle 1 back over z0 (-1); particle 3 leaves through the outlet: it was
    # already downstream of every station, so no station counts it again
    assert net.loc[0.03].tolist() == [-1, 0, 0, 0, 0]
    vol = tab.pivot(index="time", columns="station", values="volume")[list(DI.STATIONS)]
    assert np.allclose(vol.to_numpy(), net.to_numpy() * m / rho)
    assert tab["mean_vz"].isna().all()                              # no particle in any slab


# ------------------------------------------------------------------------------ LIGGGHTS runs
@pytest.fixture(scope="module")
def ci_geometry(tmp_path_factory):
    cfg = ci_config()
    d = tmp_path_factory.mktemp("geometry")
    G.write_geometry(cfg, d)
    return d


def end_step(cfg, t):
    return int(round(t / float(cfg["dem"]["timestep"])))


@pytest.fixture(scope="module")
def run_a(ci_geometry, tmp_path_factory):
    cfg = ci_config()
    root = tmp_path_factory.mktemp("run_a")
    info = DR.run_dem(cfg, ci_geometry, root / "work", root / "dem", end_step=end_step(cfg, END_TIME))
    return cfg, root, info


def read_dump(path):
    with open(path) as fh:
        lines = fh.readlines()
    step, n = int(lines[1]), int(lines[3])
    cols = lines[8].split()[2:]
    data = np.loadtxt(lines[9:9 + n], ndmin=2) if n else np.zeros((0, len(cols)))
    return step, pd.DataFrame(data, columns=cols)


@pytest.mark.tool
def test_mass_bookkeeping(run_a):
    cfg, root, info = run_a
    counts = pd.read_csv(root / "dem" / "counts.csv")
    assert len(counts) == round(END_TIME / 0.01)
    # inserted = in domain + removed + lost, and nothing is lost from this machine
    assert np.all(counts.inserted == counts.in_domain + counts.removed + counts.lost)
    assert np.all(counts.lost <= cfg["dem"]["guards"]["max_lost_fraction"] * counts.inserted)
    assert np.all(np.diff(counts.inserted) >= 0) and np.all(np.diff(counts.removed) >= 0)
    assert counts.inserted.iloc[0] >= info["prefill_count"] > 0
    assert counts.max_overlap_ratio.max() <= cfg["dem"]["guards"]["max_overlap_ratio"]


@pytest.mark.tool
def test_positive_throughput_once_flowing(run_a):
    cfg, root, info = run_a
    tab = pd.read_csv(root / "dem" / "throughput.csv")
    counts = pd.read_csv(root / "dem" / "counts.csv")
    assert counts.removed.iloc[-1] > 0, "nothing left through the gap"
    t_flow = counts.time[counts.removed > 0].iloc[0]
    late = tab[tab.time > t_flow].groupby("station").volume.sum()
    assert (late > 0).all(), late
    assert set(tab.station) == set(DI.STATIONS)
    assert np.isfinite(tab.volume).all()


@pytest.mark.tool
def test_slab_crossings_match_throughput_at_z1(run_a):
    # Independent check of the station bookkeeping: particles crossing z1 between consecutive
    # slab snapshots (ids present in both; |dz| per interval << slab half width) must equal the
    # net count the LIGGGHTS reductions give for z1, interval by interval.
    cfg, root, info = run_a
    z1 = cfg["geometry"]["stations"]["z1"]
    files = sorted((root / "dem" / "slab").glob("slab.*.dump"))
    assert len(files) >= 20
    tab = pd.read_csv(root / "dem" / "throughput.csv")
    z1tab = tab[tab.station == "z1"].set_index("time")
    dt = info["timestep"]
    checked = 0
    prev = read_dump(files[0])
    for f in files[1:]:
        cur = read_dump(f)
        a = prev[1].set_index("id")
        b = cur[1].set_index("id")
        common = a.index.intersection(b.index)
        za, zb = a.loc[common, "z"], b.loc[common, "z"]
        forward = ((za <= z1) & (zb > z1)).sum()
        backward = ((za > z1) & (zb <= z1)).sum()
        # dumps print 6 significant digits (1e-6 m here): a particle printed within 1e-6 m of
        # the plane is on an unknown side, so each such particle may account for one count
        ambiguous = (((za - z1).abs() <= 1e-6) | ((zb - z1).abs() <= 1e-6)).sum()
        t = round(cur[0] * dt, 10)
        assert abs(forward - backward - z1tab.loc[t, "count"]) <= ambiguous, t
        checked += 1
        prev = cur
    assert checked >= 19
    # and the slab holds exactly the contract's columns and z range
    step, df = read_dump(files[-1])
    assert list(df.columns) == ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass"]
    lo, hi = info["slab_z_range"]
    assert df.z.between(lo, hi).all()


@pytest.mark.tool
def test_reproducible_without_restart(run_a, ci_geometry, tmp_path):
    # Same config + seed, no restart read: records and snapshots are identical (serial LIGGGHTS
    # is deterministic), so the comparison is exact.
    cfg, root, _ = run_a
    DR.run_dem(cfg, ci_geometry, tmp_path / "work", tmp_path / "dem", end_step=end_step(cfg, SHORT_END))
    a = DR.merged_records(root / "work")
    b = DR.merged_records(tmp_path / "work")
    assert np.array_equal(a[:len(b)], b)
    for f in sorted((tmp_path / "dem" / "slab").glob("*.dump")):
        assert f.read_bytes() == (root / "dem" / "slab" / f.name).read_bytes()


@pytest.mark.tool
def test_throughput_rises_with_screw_speed(run_a, ci_geometry, tmp_path):
    # Screw delivery is proportional to speed at a given fill (Mazor §1, refs [1, 2]); inside the
    # pre-filled barrel (station z0) doubling the speed must raise the delivered volume clearly.
    cfg, root, _ = run_a
    fast = deep_merge(cfg, {"operation": {"screw_rpm": 2 * cfg["operation"]["screw_rpm"]}})
    DR.run_dem(fast, ci_geometry, tmp_path / "work", tmp_path / "dem", end_step=end_step(cfg, SHORT_END))
    window = (0.05, SHORT_END + 1e-9)
    def delivered(path):
        tab = pd.read_csv(path)
        sel = (tab.station == "z0") & tab.time.between(*window)
        return tab[sel].volume.sum()
    slow_v, fast_v = delivered(root / "dem" / "throughput.csv"), delivered(tmp_path / "dem" / "throughput.csv")
    assert slow_v > 0
    assert fast_v > 1.3 * slow_v, (slow_v, fast_v)


@pytest.mark.tool
def test_resume_after_kill(run_a, ci_geometry, tmp_path):
    cfg, root, _ = run_a
    overlay = tmp_path / "short.yaml"
    import yaml
    overlay.write_text(yaml.safe_dump(SHORT))
    cmd = [sys.executable, "-m", "workflow_scripts.dem.run", "--scene", "ci", "--override", str(overlay),
           "--geometry", str(ci_geometry), "--work", str(tmp_path / "work"), "--out", str(tmp_path / "dem"),
           "--end-time", str(END_TIME)]
    proc = subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # kill the runner (LIGGGHTS dies with it) once a restart beyond the first has been passed
    deadline = time.time() + 240
    while time.time() < deadline:
        s = DR.usable_restart(tmp_path / "work", 10 ** 9) if (tmp_path / "work" / "restart").exists() else None
        if s is not None and s >= end_step(cfg, 0.15):
            break
        time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    time.sleep(0.5)
    first = DR.usable_restart(tmp_path / "work", 10 ** 9)
    assert first is not None and first < end_step(cfg, END_TIME)
    rows_before = DR.merged_records(tmp_path / "work")
    assert rows_before[-1, 0] > first                        # it was killed after the restart
    subprocess.run(cmd, cwd=REPO_ROOT, check=True, stdout=subprocess.DEVNULL, timeout=600)
    a = DR.merged_records(root / "work")
    b = DR.merged_records(tmp_path / "work")
    # every output interval exactly once, nothing lost or duplicated
    assert np.array_equal(a[:, 0], b[:, 0])
    # up to the restart both runs are the same computation: identical
    upto = b[:, 0] <= first
    assert np.array_equal(a[upto], b[upto])
    # after it the resumed run continues the same physics (restarts re-sort and re-neighbour, so
    # not bit for bit): particle counts agree within a few per cent at the end
    ca, cb = pd.read_csv(root / "dem" / "counts.csv"), pd.read_csv(tmp_path / "dem" / "counts.csv")
    assert len(ca) == len(cb)
    assert abs(ca.inserted.iloc[-1] - cb.inserted.iloc[-1]) <= 0.05 * ca.inserted.iloc[-1]
    slabs_a = sorted(f.name for f in (root / "dem" / "slab").glob("*.dump"))
    slabs_b = sorted(f.name for f in (tmp_path / "dem" / "slab").glob("*.dump"))
    assert slabs_a == slabs_b
    assert np.all(cb.inserted == cb.in_domain + cb.removed + cb.lost)


RELAX = {"dem": {"knobs": {"prefill_channel_radius_scale": 0.9}, "phases": {"relax_time": 0.01}}}


def test_overlapping_prefill_needs_relaxation():
    with pytest.raises(ConfigError, match="dem.phases.relax_time"):
        ci_config({"dem": {"knobs": {"prefill_channel_radius_scale": 0.9}}})
    with pytest.raises(ConfigError, match="dem.phases.relax_time"):
        ci_config({"dem": {"phases": {"relax_time": 0.05}}})          # longer than loading (0.02 s)


@pytest.mark.tool
def test_overlapping_prefill_relaxes(ci_geometry, tmp_path):
    # Channel packed at 0.9 r: overlaps up to 0.1 (r_i + r_j), i.e. up to 0.24 r_min. After the
    # displacement-capped, damped relaxation (0.01 s = 400 steps at <= 0.002 r_min per step, 0.8
    # r_min of travel) the packing must carry contacts as in a running machine (the ci run's
    # max overlap is ~3 % of r_min, spikes to ~8 %: below the ci guard of 12 %) and keep every particle.
    cfg = ci_config(RELAX)
    p = DI.dem_parameters(cfg, json.loads((ci_geometry / "geometry.json").read_text()))
    pos, radii = DI.prefill_particles(cfg, p)
    pairs = cKDTree(pos).query_pairs(2 * p["r_max"], output_type="ndarray")
    overlap = radii[pairs[:, 0]] + radii[pairs[:, 1]] - np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    assert overlap.max() / p["r_min"] > 0.12                       # the start is beyond the guard
    info = DR.run_dem(cfg, ci_geometry, tmp_path / "work", tmp_path / "dem", end_step=end_step(cfg, 0.05))
    counts = pd.read_csv(tmp_path / "dem" / "counts.csv")
    after = counts[counts.time > 0.01 + 1e-9]
    assert after.max_overlap_ratio.max() < cfg["dem"]["guards"]["max_overlap_ratio"]
    assert counts.lost.max() == 0 and info["prefill_count"] == len(pos)
    frac = info["prefill_solid_fraction"]
    assert frac["channel"] > 0.34                                  # denser than the non-overlapping 0.30


@pytest.mark.tool
def test_overlap_guard_stops_the_run(ci_geometry, tmp_path):
    cfg = ci_config({"dem": {"guards": {"max_overlap_ratio": 1e-6}}})
    with pytest.raises(DR.DemRunError, match="max overlap / r_min"):
        DR.run_dem(cfg, ci_geometry, tmp_path / "work", tmp_path / "dem", end_step=end_step(cfg, 0.05))


def test_dem_run_layout_refusals():
    # insertion must happen upstream of every station, and the insertion box must fit particles
    cfg = load_config("ci")
    with pytest.raises(ConfigError, match="geometry.hopper.length"):
        validate_config(deep_merge(cfg, {"geometry": {"hopper": {"length": 0.035}}}))
    with pytest.raises(ConfigError, match="dem.hopper_fill.depth"):
        validate_config(deep_merge(cfg, {"dem": {"hopper_fill": {"depth": 0.004}}}))
    with pytest.raises(ConfigError, match="dem.phases.transient_time"):
        validate_config(deep_merge(cfg, {"dem": {"phases": {"transient_time": 0.355}}}))


@pytest.mark.tool
def test_dem_rule_via_snakemake(tmp_path):
    # The rule wiring: the real workflow builds the DEM machine + dem and every declared output exists.
    # A fast screw (240 rpm, T_S = 0.25 s) keeps the one recorded turn short; physics is tested above.
    from tests.rule_harness import run_rule

    overrides = {"operation": {"screw_rpm": 240},
                 "dem": {"phases": {"loading_time": 0.02, "transient_time": 0.08}}}
    run_rule(["results/ci/dem/run.json"], tmp_path, scene="ci", overrides=overrides,
             allowed_rules=["geometry_dem", "dem_run"])
    out = tmp_path / "results" / "ci" / "dem"
    info = json.loads((out / "run.json").read_text())
    assert info["screw_period"] == pytest.approx(0.25)
    assert info["phase_start_times"] == pytest.approx({"loading": 0.0, "transient": 0.02, "recording": 0.1})
    counts = pd.read_csv(out / "counts.csv")
    assert counts.time.iloc[-1] == pytest.approx(0.35)
    assert len(list((out / "slab").glob("slab.*.dump"))) == round((0.35 - 0.02) / 0.01) + 1
    assert (tmp_path / "results" / "ci" / "benchmarks" / "dem_run.tsv").exists()


FIXTURE = REPO_ROOT / "tests" / "fixtures" / "dem_ci"


def test_committed_fixture_keeps_the_contract():
    # committed with the repository: a missing fixture is a broken checkout, a failure (not a skip)
    for name in ("run.json", "counts.csv", "throughput.csv", "slab", "profile"):
        assert (FIXTURE / name).exists(), f"committed DEM fixture {FIXTURE / name} is missing " \
                                         "(regenerate: python tests/regenerate_dem_fixture.py)"
    size = sum(f.stat().st_size for f in FIXTURE.rglob("*") if f.is_file())
    assert size < 2_000_000
    info = json.loads((FIXTURE / "run.json").read_text())
    for key in ("timestep", "output_interval", "screw_period", "phase_start_times", "seeds",
                "particle_radius_range", "knobs", "liggghts_version", "wall_time", "fixture"):
        assert key in info, key
    counts = pd.read_csv(FIXTURE / "counts.csv")
    assert list(counts.columns) == ["time", "inserted", "in_domain", "removed", "lost", "max_overlap_ratio"]
    assert np.all(counts.inserted == counts.in_domain + counts.removed + counts.lost)
    tab = pd.read_csv(FIXTURE / "throughput.csv")
    assert list(tab.columns) == ["time", "station", "z", "volume", "count", "mean_vz"]
    assert len(tab) == 5 * len(counts)
    steps = sorted(int(f.name.split(".")[1]) for f in (FIXTURE / "slab").glob("slab.*.dump"))
    # the thinned stream starts at the recording start (the bridge's phase origin) and keeps a
    # whole multiple of the output interval between snapshots
    start = info["fixture"]["slab_from_step"]
    assert steps[0] == start == round(info["phase_start_times"]["recording"] / info["timestep"])
    assert info["fixture"]["slab_every_steps"] % info["output_every_steps"] == 0
    assert np.all(np.diff(steps) == info["fixture"]["slab_every_steps"])
    _, df = read_dump(FIXTURE / "slab" / f"slab.{steps[0]:010d}.dump")
    assert list(df.columns) == ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass"]
    r_min, r_max = info["particle_radius_range"]
    assert df.radius.between(r_min * (1 - 1e-6), r_max * (1 + 1e-6)).all()
    # mass = rho 4/3 pi r^3 (dump consistency, 6 printed digits)
    assert np.allclose(df.mass, info["particle_density"] * 4 / 3 * np.pi * df.radius ** 3, rtol=1e-5)
