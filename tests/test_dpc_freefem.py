"""freefem/dpc.idp against workflow_scripts/materials/dpc.py, and the FreeFEM closed-die verification case."""
import json
import math

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.common.config import REPO_ROOT, load_config
from workflow_scripts.common.freefem import run_freefem, write_params_idp
from workflow_scripts.common.validation import validate_config
from workflow_scripts.materials import die as materials_stage
from workflow_scripts.materials import dpc

pytestmark = pytest.mark.tool

MATERIAL = REPO_ROOT / "config" / "materials" / "mcc_ph101.yaml"
RHOS = [0.3, 0.45, 0.6, 0.8, 0.93]
TRIALS = [(0.05, 0.01, 0.5), (0.002, 0.004, 0.4), (-0.001, 0.01, 0.6), (0.03, 0.005, 0.8)]

CHECK_EDP = """
include "params.idp"
include "common/dpc.idp"
real[int] rhos = [{rhos}];
cout.precision(17);
for (int i = 0; i < rhos.n; ++i) {{
  real r = rhos[i];
  cout << "VAL " << r << " " << dpcCohesion(r) << " " << dpcBeta(r) << " " << dpcCapR(r) << " " << dpcPb(r)
       << " " << dpcPa(r) << " " << dpcYoung(r) << " " << dpcPoisson(r) << " " << dpcFs(1e6, 2e6, r) << " "
       << dpcFc(1e7, 3e6, r) << " " << dpcFt(1e6, 2e6, r) << " " << dpcF(4e6, 1e6, r) << endl;
}}
real[int] trials = [{trials}];
// one cell per trial (the return runs over all cells of a P0 space at once)
mesh Th = square(trials.n / 3, 1);
fespace dpcSpace(Th, P0);
include "common/dpc_return.idp"
int nt = Th.nt;
for (int k = 0; k < nt; ++k) {{
  int i = k % (trials.n / 3);
  dpcRetEvtr[][k] = trials[3 * i]; dpcRetEqtr[][k] = trials[3 * i + 1]; dpcRetRhon[][k] = trials[3 * i + 2];
}}
dpcReturnPQFields();
for (int i = 0; i < trials.n / 3; ++i)
  cout << "RET " << dpcRetIter[][i] << " " << dpcRetP[][i] << " " << dpcRetQ[][i] << " " << dpcRetRho[][i] << " " << dpcRetRegion[][i] << endl;
dpcSxx = -1e6; dpcSyy = -2e6; dpcSzz = -1.5e6; dpcSxy = 3e5; dpcSyz = 0; dpcSzx = 1e5;
dpcExx = -0.01; dpcEyy = -0.03; dpcEzz = 0.0; dpcExy = 0.004; dpcEyz = 0.001; dpcEzx = 0.;
dpcRho = 0.45;
int failed = dpcStressUpdateFields();
cout << "UPD " << failed << " " << dpcSxx[][0] << " " << dpcSyy[][0] << " " << dpcSzz[][0] << " " << dpcSxy[][0] << " " << dpcSyz[][0]
     << " " << dpcSzx[][0] << " " << dpcRho[][0] << endl;
"""


@pytest.fixture(scope="module")
def mat():
    return dpc.load_material(MATERIAL)


def test_freefem_include_matches_python(mat, tmp_path):
    """Same formulas, same return: agreement to round-off (functions) and to the return tolerance."""
    write_params_idp(tmp_path / "params.idp", dpc.material_freefem_params(mat))
    (tmp_path / "check.edp").write_text(CHECK_EDP.format(
        rhos=", ".join(map(str, RHOS)), trials=", ".join(str(v) for t in TRIALS for v in t)))
    out = run_freefem(tmp_path / "check.edp", tmp_path)
    vals = [list(map(float, l.split()[1:])) for l in out.splitlines() if l.startswith("VAL")]
    rets = [list(map(float, l.split()[1:])) for l in out.splitlines() if l.startswith("RET")]
    upd = [list(map(float, l.split()[1:])) for l in out.splitlines() if l.startswith("UPD")][0]
    assert upd[0] == 0                                         # every cell's return converged
    assert len(vals) == len(RHOS) and len(rets) == len(TRIALS)
    for r, v in zip(RHOS, vals):
        py = [mat.cohesion(r), mat.friction_angle(r), mat.cap_eccentricity(r), mat.hydrostatic_yield(r),
              dpc.cap_origin(mat, r), mat.youngs_modulus(r), mat.poisson_ratio(r), dpc.shear_yield(mat, 1e6, 2e6, r),
              dpc.cap_yield(mat, 1e7, 3e6, r), dpc.transition_yield(mat, 1e6, 2e6, r), dpc.yield_function(mat, 4e6, 1e6, r)]
        # printed with 17 digits: relative 1e-12 (absolute 1e-6 Pa for values crossing zero)
        np.testing.assert_allclose(v[1:], np.array(py, dtype=float), rtol=1e-12, atol=1e-6)
    for (ev, eq, rho), ret in zip(TRIALS, rets):
        p, q, rho_new, dv, ds, region = dpc.return_map_pq(mat, ev, eq, rho)
        assert ret[0] >= 0                                     # converged
        # both converge to |F| <= 1e-9 p_b from the same start: agreement within ~1e-8 relative
        np.testing.assert_allclose(ret[1:4], [p, q, rho_new], rtol=1e-7)
        assert int(ret[4]) == region
    s0 = np.array([[-1e6, 3e5, 1e5], [3e5, -2e6, 0], [1e5, 0, -1.5e6]])
    d0 = np.array([[-0.01, 0.004, 0], [0.004, -0.03, 0.001], [0, 0.001, 0]])
    s1, r1, _ = dpc.stress_update(mat, s0, d0, 0.45)
    np.testing.assert_allclose(upd[1:7], [s1[0, 0], s1[1, 1], s1[2, 2], s1[0, 1], s1[1, 2], s1[0, 2]],
                               rtol=1e-7, atol=1e-7 * np.abs(s1).max())
    assert upd[7] == pytest.approx(r1, rel=1e-9)


def test_freefem_die_case_reproduces_the_python_die_curve(mat, tmp_path):
    """Closed-die block in FreeFEM (2x2 cells, frictionless walls, imposed punch): axial stress within
    1 % and radial/axial ratio within 2 % of the Python path over rho = 0.3 -> 0.8 (the issue's
    criterion). With identical increments the two differ only by the return and Newton tolerances
    (observed ~3e-5), so the tolerances are generous; the step-converged curve is within 1 % once the
    path has turned onto the cap (rho >= 1.05 rho_start)."""
    # the schema's die-check defaults (the base config's materials.die_check), coarser in steps
    die = dict(materials_stage.die_settings(validate_config(load_config())), steps=40)
    ff = materials_stage.run_die_freefem(mat, die, tmp_path / "die_freefem.csv", log=tmp_path / "ff.log")
    assert len(ff) == 40 and ff["rho"].iloc[-1] == pytest.approx(0.8, rel=1e-9)
    cmp, stats = materials_stage.compare_die(ff, mat, 0.3, 0.8)
    assert stats["axial_max_rel_error"] < 0.01
    assert stats["ratio_max_rel_error"] < 0.02
    assert stats["density_max_abs_difference"] < 1e-9          # mass conservation: area gives rho
    assert stats["homogeneity_max"] < 1e-6                     # FE equilibrium made the block homogeneous
    assert stats["yield_max_over_pb"] < 1e-8                   # F <= tol after every update
    assert stats["axial_max_rel_error_vs_converged_above_1.05_rho_start"] < 0.01


def test_materials_rule(tmp_path):
    """The `materials` rule of the real workflow writes plots, die curve and a passed verification."""
    from tests.rule_harness import run_rule
    run_rule(["materials"], tmp_path, scene="ci", overrides={"materials": {"die_check": {"steps": 20}}})
    out = tmp_path / "results" / "ci" / "materials"
    verdict = json.loads((out / "die_verification.json").read_text())
    assert verdict["passed"] and verdict["steps"] == 20
    for png in ("yield_surface.png", "die_curve.png", "material_functions.png"):
        assert (out / png).stat().st_size > 10_000
    curve = pd.read_csv(out / "die_curve.csv")
    assert curve["axial_stress"].is_monotonic_increasing and not curve.isna().any().any()


PATH_EDP = """
include "params.idp"
include "common/dpc.idp"
// one cell per strain path (the return runs over all cells of a P0 space at once)
mesh Th = square(1, 1);
fespace dpcSpace(Th, P0);
include "common/dpc_return.idp"
cout.precision(17);
dpcSxx = 0; dpcSyy = 0; dpcSzz = 0; dpcSxy = 0; dpcSyz = 0; dpcSzx = 0; dpcRho = {rho0};
dpcEzz = 0; dpcEyz = 0; dpcEzx = 0; dpcExx = 0;
real[int] eyy = [{eyy}], exy = [{exy}];
for (int n = 0; n < eyy.n; ++n) {{
  // cell 0: the closed-die path throughout; cell 1: the same compaction, then the shear increments
  dpcEyy[][0] = eyy[n]; dpcExy[][0] = 0;
  dpcEyy[][1] = eyy[n]; dpcExy[][1] = exy[n];
  int failed = dpcStressUpdateFields();
  for (int k = 0; k < 2; ++k)
    cout << "PATH " << k << " " << n << " " << failed << " " << dpcSxx[][k] << " " << dpcSyy[][k] << " "
         << dpcSzz[][k] << " " << dpcSxy[][k] << " " << dpcRho[][k] << endl;
}}
"""


def test_freefem_return_follows_the_python_reference_along_strain_paths(mat, tmp_path):
    """The FreeFEM return (the compiled plugin the die case and the FEM call) driven increment by
    increment along a closed-die path (rho 0.35 -> ~0.6, uniaxial strain) and along the same
    compaction followed by isochoric shear (tensor shear increments, no volume change, into the
    shear and transition regions): every stress component and the plastic density equal the Python
    reference's (dpc.stress_update on the same increments) to 1e-4 of the largest stress, i.e. the
    two implementations agree on the whole history, not only on one return."""
    n_die, n_shear = 60, 40
    eyy = [-0.009] * n_die + [0.0] * n_shear          # closed die: axial compaction only
    exy = [0.0] * n_die + [0.004] * n_shear           # then shear at constant volume
    write_params_idp(tmp_path / "params.idp", dpc.material_freefem_params(mat))
    (tmp_path / "path.edp").write_text(PATH_EDP.format(rho0=0.35, eyy=", ".join(map(str, eyy)),
                                                       exy=", ".join(map(str, exy))))
    out = run_freefem(tmp_path / "path.edp", tmp_path)
    rows = [list(map(float, line.split()[1:])) for line in out.splitlines() if line.startswith("PATH")]
    assert len(rows) == 2 * (n_die + n_shear)
    for cell, shear in ((0, False), (1, True)):
        stress, rho = np.zeros((3, 3)), 0.35
        regions = set()
        ff = [r for r in rows if int(r[0]) == cell]
        for n, r in enumerate(ff):
            assert r[2] == 0                                   # every return converged
            de = np.zeros((3, 3))
            de[1, 1] = eyy[n]
            if shear:
                de[0, 1] = de[1, 0] = exy[n]
            stress, rho, region = dpc.stress_update(mat, stress, de, rho)
            regions.add(int(region))
            scale = np.abs(stress).max()
            np.testing.assert_allclose(r[3:7], [stress[0, 0], stress[1, 1], stress[2, 2], stress[0, 1]],
                                       rtol=0, atol=1e-4 * scale)
            assert r[7] == pytest.approx(rho, rel=1e-4)
        assert 3 in regions                                    # the path compacts on the cap
        if shear:
            assert regions & {1, 2}, regions                   # and the shear leaves the cap
    assert ff[n_die - 1][7] > 0.55                              # the die path reached rho > 0.55


def test_plugin_builds_once_and_names_what_is_missing(tmp_path, monkeypatch):
    """ensure_plugins compiles freefem/plugins/*.cpp into a fresh folder, leaves a current build
    alone (same .so, untouched), and without ff-c++ on PATH refuses naming the packages to install."""
    from workflow_scripts.common.freefem import FreeFemError, ensure_plugins

    build = ensure_plugins(tmp_path / "build")
    library = build / "dpc_return.so"
    assert library.stat().st_size > 0
    before = library.stat().st_mtime_ns
    ensure_plugins(build)
    assert library.stat().st_mtime_ns == before
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(FreeFemError, match="libfreefem\\+\\+-dev g\\+\\+"):
        ensure_plugins(tmp_path / "other")


TANGENT_EDP = """
include "params.idp"
include "common/dpc.idp"
mesh Th = square({n}, 1);
fespace dpcSpace(Th, P0);
include "common/dpc_return.idp"
cout.precision(17);
// per point: sxx syy szz sxy rho exx eyy exy substeps (state.txt, newline-terminated; FreeFEM literals end at 1024 values)
real[int] state(9*{n});
{{ ifstream stateFile("{state_file}"); for (int i = 0; i < state.n; ++i) {{ real v; stateFile >> v; state[i] = v; }} }}
for (int k = 0; k < Th.nt; ++k) {{
  int i = k % {n};
  dpcSxx[][k] = state[9*i]; dpcSyy[][k] = state[9*i + 1]; dpcSzz[][k] = state[9*i + 2];
  dpcSxy[][k] = state[9*i + 3]; dpcRho[][k] = state[9*i + 4]; dpcExx[][k] = state[9*i + 5];
  dpcEyy[][k] = state[9*i + 6]; dpcExy[][k] = state[9*i + 7]; dpcUpdSubsteps[][k] = state[9*i + 8];
}}
dpcSyz = 0; dpcSzx = 0; dpcEzz = 0; dpcEyz = 0; dpcEzx = 0;
int failed = dpcPlaneTangentFields();
for (int i = 0; i < {n}; ++i)
  cout << "TAN " << failed << " " << dpcUpdSubsteps[][i] << " " << dpcSxx[][i] << " " << dpcSyy[][i] << " "
       << dpcSxy[][i] << " " << dpcRho[][i] << " " << dpcReg[][i] << " "
       << dpcT00[][i] << " " << dpcT01[][i] << " " << dpcT02[][i] << " " << dpcT10[][i] << " " << dpcT11[][i] << " "
       << dpcT12[][i] << " " << dpcT20[][i] << " " << dpcT21[][i] << " " << dpcT22[][i] << endl;
"""

# (stress xx, yy, zz, xy [Pa], plastic density, increment xx, yy, xy, fewest substeps): elastic
# unloading, compaction on the cap, shear into the shear/transition side, and a forced 4 substeps
TANGENT_STATES = [
    (-2.0e6, -3.0e6, -2.2e6, 2.0e5, 0.5, 1e-4, 2e-4, -1e-4, 1),
    (-0.5e6, -0.6e6, -0.5e6, 0.0, 0.4, -0.005, -0.03, 0.001, 1),
    (-0.3e6, -0.4e6, -0.3e6, 0.0, 0.45, 0.0, -0.001, 0.02, 1),
    (-0.5e6, -0.6e6, -0.5e6, 0.0, 0.4, -0.005, -0.03, 0.001, 4),
]


def _plane_update(mat, s, de_plane, nsub):
    """Python reference: stress_update_single nsub times (nsub = 1: stress_update's first try)."""
    stress = np.array([[s[0], s[3], 0.0], [s[3], s[1], 0.0], [0.0, 0.0, s[2]]])
    de = np.array([[de_plane[0], de_plane[2], 0.0], [de_plane[2], de_plane[1], 0.0], [0.0, 0.0, 0.0]])
    rho, region = s[4], 0
    for _ in range(nsub):
        stress, rho, region = dpc.stress_update_single(mat, stress, de / nsub, rho)
    return np.array([stress[0, 0], stress[1, 1], stress[0, 1]]), rho, region


def test_plugin_tangent_is_the_derivative_of_the_python_update(mat, tmp_path):
    """dpcStressTangent (the Newton tangent of the roll FEM's elastoplastic update) against central
    differences of the Python reference update on the same states: the update itself to 1e-6 of
    its largest stress (both converge the return to 1e-9), the 3 x 3 plane-strain tangent
    d sigma_[xx, yy, xy] / d eps_[xx, yy, xy] to 1e-3 of its largest entry (forward against central
    differences of a smooth update: truncation ~1e-5); a state given a floor of 4 substeps is updated
    in exactly 4, as the Newton iteration needs (substep changes make the update jump)."""
    write_params_idp(tmp_path / "params.idp", dpc.material_freefem_params(mat))
    (tmp_path / "state.txt").write_text(" ".join(repr(float(v)) for st in TANGENT_STATES for v in st) + "\n")
    (tmp_path / "tangent.edp").write_text(TANGENT_EDP.format(n=len(TANGENT_STATES), state_file=tmp_path / "state.txt"))
    out = run_freefem(tmp_path / "tangent.edp", tmp_path)
    rows = [list(map(float, line.split()[1:])) for line in out.splitlines() if line.startswith("TAN")]
    assert len(rows) == len(TANGENT_STATES)
    regions = set()
    for st, r in zip(TANGENT_STATES, rows):
        nsub = int(st[8])
        assert r[0] == 0 and r[1] == nsub
        sig, rho, region = _plane_update(mat, st, st[5:8], nsub)
        regions.add(int(region))
        np.testing.assert_allclose(r[2:5], sig, rtol=0, atol=1e-6 * np.abs(sig).max())
        assert r[5] == pytest.approx(rho, rel=1e-9) and int(r[6]) == region
        tangent = np.array(r[7:16]).reshape(3, 3)
        ref = np.empty((3, 3))
        h = 1e-6 * max(np.abs(st[5:8]).max(), 1e-4)
        for b in range(3):
            up, dn = np.array(st[5:8], float), np.array(st[5:8], float)
            up[b] += h
            dn[b] -= h
            ref[:, b] = (_plane_update(mat, st, up, nsub)[0] - _plane_update(mat, st, dn, nsub)[0]) / (2 * h)
        np.testing.assert_allclose(tangent, ref, rtol=0, atol=1e-3 * np.abs(ref).max())
    assert {0, 3} <= regions and regions & {1, 2}, regions   # elastic, cap and shear side all tested


def _constant_pressure_shear_path(mat, rho0, p_target, n_steps, shear_step):
    """Strain increments (exx = eyy = ezz = e_v/3, exy) of a shear at constant mean stress: first a
    hydrostatic loading to p_target, then per step the shear increment shear_step with the
    volumetric increment that holds p (a secant root of the Python reference update, to 1e-9 p)."""
    from scipy.optimize import brentq

    def update(stress, rho, ev, exy):
        de = np.diag([ev / 3.0] * 3)
        de[0, 1] = de[1, 0] = exy
        return dpc.stress_update(mat, stress, de, rho)

    stress, rho = np.zeros((3, 3)), rho0
    increments = []
    ev = brentq(lambda e: -np.trace(update(stress, rho, e, 0.0)[0]) / 3.0 - p_target, -0.05, 0.0, xtol=1e-14)
    increments.append((ev, 0.0))
    stress, rho, _ = update(stress, rho, ev, 0.0)
    for _ in range(n_steps):
        ev = brentq(lambda e: -np.trace(update(stress, rho, e, shear_step)[0]) / 3.0 - p_target,
                    -0.02, 0.02, xtol=1e-14)
        increments.append((ev, shear_step))
        stress, rho, _ = update(stress, rho, ev, shear_step)
    return increments


CP_SHEAR_EDP = """
include "params.idp"
include "common/dpc.idp"
mesh Th = square(1, 1);
fespace dpcSpace(Th, P0);
include "common/dpc_return.idp"
cout.precision(17);
dpcSxx = 0; dpcSyy = 0; dpcSzz = 0; dpcSxy = 0; dpcSyz = 0; dpcSzx = 0; dpcRho = {rho0};
dpcEyz = 0; dpcEzx = 0;
real[int] ev = [{ev}], exy = [{exy}];
for (int n = 0; n < ev.n; ++n) {{
  dpcExx = ev[n]/3; dpcEyy = ev[n]/3; dpcEzz = ev[n]/3; dpcExy = exy[n];
  int failed = dpcStressUpdateFields();
  cout << "CPS " << n << " " << failed << " " << dpcSxx[][0] << " " << dpcSyy[][0] << " " << dpcSzz[][0] << " "
       << dpcSxy[][0] << " " << dpcRho[][0] << " " << dpcReg[][0] << endl;
}}
"""


def _plugin_against_reference_on_path(mat, tmp_path, rho0, inc, density_floor=0.0, floor_fade=0.0):
    """Run the plugin's update along the increments inc = [(e_v, e_xy), ...] (CP_SHEAR_EDP, one cell)
    and the Python reference on the same increments; every stress component and the plastic density
    agree to 1e-4 of the largest stress, every return converges, the regions agree. Returns the
    plugin's rows and the reference's regions."""
    params = dpc.material_freefem_params(mat, density_floor=density_floor, floor_fade=floor_fade)
    write_params_idp(tmp_path / "params.idp", params)
    (tmp_path / "path.edp").write_text(CP_SHEAR_EDP.format(rho0=rho0, ev=", ".join(repr(e) for e, _ in inc),
                                                           exy=", ".join(repr(g) for _, g in inc)))
    out = run_freefem(tmp_path / "path.edp", tmp_path)
    rows = [list(map(float, line.split()[1:])) for line in out.splitlines() if line.startswith("CPS")]
    assert len(rows) == len(inc)
    stress, rho, regions = np.zeros((3, 3)), rho0, []
    for (ev, exy), r in zip(inc, rows):
        assert r[1] == 0
        de = np.diag([ev / 3.0] * 3)
        de[0, 1] = de[1, 0] = exy
        stress, rho, region = dpc.stress_update(mat, stress, de, rho, density_floor, floor_fade)
        regions.append(int(region))
        scale = np.abs(stress).max()
        np.testing.assert_allclose(r[2:6], [stress[0, 0], stress[1, 1], stress[2, 2], stress[0, 1]],
                                   rtol=0, atol=1e-4 * scale)
        assert r[6] == pytest.approx(rho, rel=1e-4) and int(r[7]) == region
    return rows, regions


def test_freefem_return_follows_the_python_reference_at_constant_pressure(mat, tmp_path):
    """The FreeFEM return along a shear at constant mean stress (p = 1.5 MPa after a hydrostatic
    loading at rho 0.45; the volumetric increments that hold p come from the Python reference):
    every stress component and the plastic density equal the reference's to 1e-4 of the largest
    stress, p stays at 1.5 MPa to 1e-6 in FreeFEM too, and the path reaches the shear side (the
    only way to hold p while shearing plastically), where the Abaqus potential dilates the powder."""
    rho0, p_target = 0.45, 1.5e6
    inc = _constant_pressure_shear_path(mat, rho0, p_target, n_steps=40, shear_step=0.002)
    rows, regions = _plugin_against_reference_on_path(mat, tmp_path, rho0, inc)
    for r in rows:
        assert -(r[2] + r[3] + r[4]) / 3.0 == pytest.approx(p_target, rel=1e-6)
    assert regions[-1] == 1, regions                 # the shear ends on the shear line
    assert rows[-1][6] < rows[1][6]                   # which dilates (plastic density falls)


@pytest.mark.xfail(strict=True, reason="the return's Newton iteration fails where the continuation crosses "
                   "the shear/cap corner (p = p_a, the transition arc of alpha = 0.01): 41 of the 400 points "
                   "still fall back to 2-4 substeps and jump by ~1e5 Pa; a return solved per surface would fix it")
def test_plugin_update_is_continuous_along_growing_increments(mat, tmp_path):
    """The plugin's update as a function of the increment size, from a stressed state at the inlet
    density (a roll-FEM cell: sigma_xx -12.6 MPa; compaction with shear, lambda from 0.02 to 1 at
    400 points, one per cell): every point needs one backward-Euler step (the continuation of the
    return, no substeps) and neighbouring points differ by at most 3 x the mean slope over the range
    times the spacing. With substeps as the fallback the same path changed from 1 to 256 substeps
    and back between neighbours, moving the stress by ~1e5 Pa (the Newton iteration of the roll FEM
    then stalls at that noise)."""
    n = 400
    lams = np.linspace(0.02, 1.0, n)
    base = (-1.25958e7, 1.70234e6, -1.73512e5, 1.21153e6, 0.3)
    de = np.array([-0.313904, 0.0453806, 0.0311166])
    (tmp_path / "state.txt").write_text(" ".join(repr(float(v)) for lam in lams for v in (*base, *(lam * de), 1)) + "\n")
    write_params_idp(tmp_path / "params.idp", dpc.material_freefem_params(mat))
    (tmp_path / "path.edp").write_text(TANGENT_EDP.format(n=n, state_file=tmp_path / "state.txt"))
    out = run_freefem(tmp_path / "path.edp", tmp_path)
    rows = np.array([list(map(float, line.split()[1:])) for line in out.splitlines() if line.startswith("TAN")])
    assert rows.shape[0] == n and (rows[:, 0] == 0).all()
    assert (rows[:, 1] == 1).all()                                  # one step everywhere
    sig = rows[:, 2:5]
    jumps = np.abs(np.diff(sig, axis=0)).max(axis=1)
    mean_slope = np.abs(sig[-1] - sig[0]).max() / (lams[-1] - lams[0])
    assert jumps.max() <= 3.0 * mean_slope * (lams[1] - lams[0]), (jumps.max(), mean_slope * (lams[1] - lams[0]))
    # and the end point is the Python reference's single step
    ref, rho, _ = _plane_update(mat, base, de, 1)
    np.testing.assert_allclose(sig[-1], ref, rtol=0, atol=1e-6 * np.abs(ref).max())


def test_freefem_density_floor_follows_the_python_reference(mat, tmp_path):
    """The return's density floor in the plugin (dpcDensityFloor) against the Python reference
    (density_floor, floor_fade of dpc.stress_update): isotropic compaction of the poured powder
    (rho 0.3), then extension with shear, which on the shear side would dilate the powder. With the
    floor at 0.3 (fade 0.05) every stress component and the plastic density equal the reference's
    to 1e-4 of the largest stress along the whole path, which passes through the cap and the
    shear line, where the faded dilatancy keeps the density above the floor; it falls below only
    at the apex, where tension parts the powder."""
    inc = [(-0.002, 0.0)] * 20 + [(0.002, 0.003)] * 40     # to the cap (rho 0.3007), then dilating
    rows, regions = _plugin_against_reference_on_path(mat, tmp_path, 0.3, inc, density_floor=0.3, floor_fade=0.05)
    assert {dpc.REGION_CAP, dpc.REGION_SHEAR} <= set(regions), regions
    for r in rows:                  # below the floor only where tension parts the powder (q = 0)
        if r[6] < 0.3:
            sxx, syy, szz, sxy = r[2:6]
            q = math.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3.0 * sxy ** 2)
            assert q <= 1e-6 * max(abs(sxx), abs(syy), abs(szz), 1.0)
