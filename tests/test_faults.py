"""Faults injected into a real workflow run: hard kills and a second invocation on the same folder.

The scene is uniform-feed on the plane-strain CI mesh (no DEM; the FEM job takes ~15-30 s), run by
the real Snakemake workflow in a scratch folder (tests/rule_harness.py). The DEM's own kill-and-resume
test is tests/test_dem.py::test_resume_after_kill.

* FreeFEM killed with SIGKILL mid-run (as the kernel's OOM killer would): Snakemake reports the
  failed rule, no FEM output is left, and the same command run again gives the tables of an
  uninterrupted run, byte for byte (the FEM is deterministic: one process, a direct solver).
* Snakemake itself killed with SIGKILL (a lost terminal, a crashed node): its lock stays behind,
  so the same command is refused with Snakemake's "cannot be locked" message until ``--unlock``
  (docs/troubleshooting.md, "Resuming"); after it, ``--rerun-incomplete`` finishes the run with the
  same bytes.
* A second invocation while one runs: refused by the lock, the first one finishes unharmed.
* The bridge's coarse graining (ci scene, the committed DEM fixture standing in for LIGGGHTS) killed
  with SIGKILL mid-run: no output of it is left, and the rerun writes the coarse-grained fields of an
  uninterrupted run exactly.
"""
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rule_harness import place_dem_fixture, run_snakemake, snakemake_cmd

pytestmark = [pytest.mark.tool,
              pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")]

SCENE = "uniform-feed"
SMALL = {"fem": {"mesh": {"inlet_ny": 11, "n_axial": 16}, "output": {"vtk_every": 0}}}
FEM_TABLES = ("gap.csv", "roll_profile.csv", "mass_flux.csv", "solver_history.csv")
TARGET = [f"results/{SCENE}/fem/summary.json"]


BRIDGE_TARGET = ["results/ci/bridge/cg_snapshots.npz"]
BRIDGE_RULES = ["bridge_steady_state", "bridge_coarse_grain"]
# a fine CG grid, so the coarse graining runs long enough (several seconds) to be killed in the middle
FINE_CG = {"coarse_graining": {"nx": 200, "ny": 130}}


def fem_dir(root: Path) -> Path:
    return root / "results" / SCENE / "fem"


def freefem_pids_under(root: Path) -> list[int]:
    """PIDs of FreeFem++ processes whose working directory is inside ``root``."""
    return pids_under(root, lambda argv: argv[0].endswith(b"FreeFem++"))


def pids_under(root: Path, match) -> list[int]:
    """PIDs of processes whose working directory is inside ``root`` and whose argv ``match``es."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            argv = (proc / "cmdline").read_bytes().split(b"\0")
            cwd = os.readlink(proc / "cwd")
        except OSError:
            continue
        if argv and argv[0] and cwd.startswith(str(root)) and match(argv):
            pids.append(int(proc.name))
    return pids


def start_workflow(root: Path, extra=()) -> subprocess.Popen:
    root.mkdir(parents=True, exist_ok=True)
    cmd = snakemake_cmd(root, SCENE, SMALL, ["--cores", "1", *TARGET, *extra])
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True,
                            env=dict(os.environ, FF_LOADPATH="/usr/lib/freefem++"))


def wait_for_freefem(root: Path, proc: subprocess.Popen, running_for: float = 3.0, timeout: float = 300) -> list[int]:
    """Wait until FreeFEM has run ``running_for`` seconds in ``root``; its PIDs."""
    t_end = time.monotonic() + timeout
    first_seen = None
    while time.monotonic() < t_end:
        pids = freefem_pids_under(root)
        if pids and first_seen is None:
            first_seen = time.monotonic()
        if pids and time.monotonic() - first_seen >= running_for:
            return pids
        if proc.poll() is not None:
            pytest.fail(f"the workflow ended (exit {proc.returncode}) before FreeFEM ran:\n{proc.stdout.read()[-3000:]}")
        time.sleep(0.2)
    pytest.fail("FreeFEM did not start within the timeout")


def table_bytes(root: Path) -> dict[str, bytes]:
    return {name: (fem_dir(root) / name).read_bytes() for name in FEM_TABLES}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run: the FEM tables to compare with."""
    root = tmp_path_factory.mktemp("uninterrupted")
    run_snakemake(root, TARGET, scene=SCENE, overrides=SMALL)
    return table_bytes(root)


def test_freefem_killed_hard_leaves_no_output_and_the_rerun_is_identical(reference, tmp_path):
    proc = start_workflow(tmp_path)
    for pid in wait_for_freefem(tmp_path, proc):
        os.kill(pid, signal.SIGKILL)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode != 0
    assert "Error in rule fem_solve" in out, out[-3000:]
    # the stage writes its outputs only after FreeFEM returns, and Snakemake removes what a failed job left
    assert not any((fem_dir(tmp_path) / name).exists() for name in ("summary.json", *FEM_TABLES))
    # the same command again: no unlock, no flag needed
    run_snakemake(tmp_path, TARGET, scene=SCENE, overrides=SMALL)
    assert table_bytes(tmp_path) == reference


def test_snakemake_killed_hard_needs_unlock_then_resumes_identically(reference, tmp_path):
    proc = start_workflow(tmp_path)
    wait_for_freefem(tmp_path, proc)
    os.killpg(proc.pid, signal.SIGKILL)   # Snakemake, the job script and FreeFEM at once
    proc.communicate(timeout=60)
    for pid in freefem_pids_under(tmp_path):   # (a process group kill reaches them; belt and braces)
        os.kill(pid, signal.SIGKILL)
    assert not (fem_dir(tmp_path) / "summary.json").exists()
    again = run_snakemake(tmp_path, TARGET, scene=SCENE, overrides=SMALL, check=False)
    assert again.returncode != 0 and "cannot be locked" in again.stdout + again.stderr, again.stderr[-3000:]
    run_snakemake(tmp_path, scene=SCENE, overrides=SMALL, extra=["--unlock"])
    run_snakemake(tmp_path, TARGET, scene=SCENE, overrides=SMALL, extra=["--rerun-incomplete"])
    assert table_bytes(tmp_path) == reference


def test_a_second_invocation_on_the_same_folder_is_refused(reference, tmp_path):
    first = start_workflow(tmp_path)
    wait_for_freefem(tmp_path, first, running_for=0.5)
    second = run_snakemake(tmp_path, TARGET, scene=SCENE, overrides=SMALL, check=False)
    assert second.returncode != 0 and "cannot be locked" in second.stdout + second.stderr, second.stderr[-3000:]
    out, _ = first.communicate(timeout=600)
    assert first.returncode == 0, out[-3000:]
    assert table_bytes(tmp_path) == reference


def test_bridge_killed_hard_leaves_no_output_and_the_rerun_is_identical(tmp_path):
    ref, hit = tmp_path / "uninterrupted", tmp_path / "killed"
    for root in (ref, hit):
        place_dem_fixture(root, "ci")   # the committed DEM output in place of the LIGGGHTS run
    run_snakemake(ref, BRIDGE_TARGET, scene="ci", overrides=FINE_CG, extra=["--allowed-rules", *BRIDGE_RULES])
    cmd = snakemake_cmd(hit, "ci", FINE_CG, ["--cores", "1", *BRIDGE_TARGET, "--allowed-rules", *BRIDGE_RULES])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    is_cg = lambda argv: any(a.endswith(b"coarse_grain.py") for a in argv)   # Snakemake's copy of the rule script
    t_end, pids = time.monotonic() + 300, []
    while time.monotonic() < t_end and not pids and proc.poll() is None:
        pids = pids_under(hit, is_cg)
        time.sleep(0.1)
    assert pids, f"bridge_coarse_grain did not start:\n{proc.communicate()[0][-3000:]}"
    time.sleep(1.0)   # mid-run (FINE_CG: ~4-6 s of coarse graining)
    for pid in pids_under(hit, is_cg):
        os.kill(pid, signal.SIGKILL)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode != 0 and "Error in rule bridge_coarse_grain" in out, out[-3000:]
    bridge = hit / "results" / "ci" / "bridge"
    assert not (bridge / "cg_snapshots.npz").exists()
    run_snakemake(hit, BRIDGE_TARGET, scene="ci", overrides=FINE_CG, extra=["--allowed-rules", *BRIDGE_RULES])
    assert (bridge / "steady_state.json").read_bytes() == (ref / "results/ci/bridge/steady_state.json").read_bytes()
    with np.load(bridge / "cg_snapshots.npz") as got, np.load(ref / "results/ci/bridge/cg_snapshots.npz") as want:
        assert sorted(got.files) == sorted(want.files)
        for key in want.files:   # the same numbers bit for bit (NaN at the same masked nodes)
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)
