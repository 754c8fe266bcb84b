"""software.runtime: host vs podman command lines of both solver launchers, the validated config
key, and the MPI process count under Slurm. Fast: nothing is started, podman is not needed (the
end-to-end runs are scripts: scripts/podman-ci.sh, scripts/slurm-localhost.sh, docs/cluster.md)."""
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from workflow_scripts.common import freefem, preflight, runtime
from workflow_scripts.common.config import REPO_ROOT
from workflow_scripts.common.validation import ConfigError, load_config, validate_config
from workflow_scripts.dem import run as dem_run


@pytest.fixture(scope="module")
def ci_cfg():
    return validate_config(load_config("ci"))


def with_runtime(cfg, **software):
    out = dict(cfg)
    out["software"] = {**cfg["software"], **software}
    return out


def test_default_is_host_and_validated(ci_cfg):
    sw = ci_cfg["software"]
    assert sw["runtime"] == "host"
    assert sw["image"] == runtime.DEFAULT_IMAGE
    assert sw["container"] is None
    assert sw["podman"]["oci_runtime"] == "runc"
    assert runtime.settings(ci_cfg)["runtime"] == "host"
    assert runtime.settings(None)["runtime"] == "host"


@pytest.mark.parametrize("software, key", [
    ({"runtime": "docker"}, "software.runtime"),
    ({"runtime": "podman", "image": "bad image name"}, "software.image"),
    ({"podman": {"ulimits": ["nofile=lots"]}}, "software.podman.ulimits"),
    ({"typo": 1}, "software"),
])
def test_bad_software_refused_naming_the_key(software, key):
    cfg = load_config("ci")
    cfg["software"] = software
    with pytest.raises(ConfigError) as exc:
        validate_config(cfg)
    assert key in str(exc.value)


def test_settings_refuses_unknown_runtime():
    with pytest.raises(runtime.RuntimeConfigError, match="software.runtime"):
        runtime.settings({"software": {"runtime": "lxc"}})


def test_host_commands_unchanged(ci_cfg, monkeypatch, tmp_path):
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: f"/usr/bin/{name}")
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    cmd = dem_run.liggghts_command("in.0.liggghts", 1, ci_cfg, cwd=tmp_path, extra=["-log", "log.0"])
    assert cmd == ["/usr/bin/stdbuf", "-o0", "-e0", "/usr/bin/liggghts", "-in", "in.0.liggghts", "-log", "log.0"]
    cmd = dem_run.liggghts_command("in.0.liggghts", 2, ci_cfg, cwd=tmp_path)
    assert cmd[3:7] == ["mpirun", "--allow-run-as-root", "-np", "2"]
    assert runtime.wrap(["FreeFem++", "x.edp"], ci_cfg, cwd=tmp_path) == ["FreeFem++", "x.edp"]
    assert freefem.freefem_executable(ci_cfg) == "/usr/bin/FreeFem++"


def test_host_missing_tool_names_the_install(ci_cfg, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None)
    with pytest.raises(dem_run.DemRunError, match="apt-get install liggghts"):
        dem_run.liggghts_command("in.0.liggghts", 1, ci_cfg)
    with pytest.raises(freefem.FreeFemError, match="freefem"):
        freefem.freefem_executable(ci_cfg)


def podman_line(cmd):
    """(options before the image, image, command in the image)"""
    i = cmd.index(runtime.DEFAULT_IMAGE)
    return cmd[:i], cmd[i + 1:]


def mounts(opts):
    return [opts[i + 1] for i, o in enumerate(opts) if o == "-v"]


def test_podman_liggghts_command(ci_cfg, monkeypatch, tmp_path):
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None)   # nothing on the host's PATH
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    monkeypatch.chdir(tmp_path)
    work = tmp_path / "results" / "ci" / "dem_work"
    cfg = with_runtime(ci_cfg, runtime="podman")
    cmd = dem_run.liggghts_command("in.0.liggghts", 2, cfg, cwd=work, extra=["-log", "log.0.liggghts"])
    opts, inner = podman_line(cmd)
    assert opts[:5] == ["podman", "--runtime", "runc", "run", "--rm"]
    assert "--network" in opts and "--shm-size" in opts
    assert [o for o in opts if o.startswith("nofile=") or o.startswith("nproc=")] == runtime.host_ulimits()
    # repository and Snakemake's working directory at their own paths; the work dir is inside the latter
    assert mounts(opts) == [f"{REPO_ROOT}:{REPO_ROOT}", f"{tmp_path}:{tmp_path}"]
    assert opts[opts.index("-w") + 1] == str(work)
    assert inner == ["stdbuf", "-o0", "-e0", "mpirun", "--allow-run-as-root", "-np", "2",
                     "liggghts", "-in", "in.0.liggghts", "-log", "log.0.liggghts"]
    assert not any(o.startswith("SLURM") for o in opts)


def test_podman_freefem_command(ci_cfg, monkeypatch, tmp_path):
    """run_freefem starts the wrapped command: FF_LOADPATH/FF_INCLUDEPATH passed with -e, the run
    directory as -w, and a run directory outside the working directory mounted as well."""
    seen = {}

    class FakeProc:
        def __init__(self, cmd, cwd=None, env=None, **kw):
            seen.update(cmd=cmd, cwd=cwd, env=env)
            self.stdout = iter(["done\n"])

        def wait(self, timeout=None):
            return 0

    freefem.ensure_plugins()   # the plugin is built on the host (before which() is faked)
    monkeypatch.setattr(subprocess, "Popen", FakeProc)
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None)
    workdir = tmp_path / "wd"
    workdir.mkdir()
    monkeypatch.chdir(workdir)
    run_dir = tmp_path / "elsewhere" / "run"
    cfg = with_runtime(ci_cfg, runtime="podman", podman={**ci_cfg["software"]["podman"], "extra_args": ["--cpus", "1"]})
    freefem.run_freefem(REPO_ROOT / "freefem" / "materials" / "die.edp", run_dir, cfg=cfg)
    opts, inner = podman_line(seen["cmd"])
    assert inner[0] == "FreeFem++" and inner[-1].endswith("die.edp")
    # the project's plugin folder first (built on the host, mounted with the repository)
    assert f"FF_LOADPATH={freefem.PLUGIN_BUILD_DIR};{freefem.FF_LOADPATH}" in opts
    assert f"FF_INCLUDEPATH={freefem.FREEFEM_DIR}" in opts
    assert f"{run_dir}:{run_dir}" in mounts(opts) and f"{workdir}:{workdir}" in mounts(opts)
    assert opts[opts.index("-w") + 1] == str(run_dir)
    assert opts[-2:] == ["--cpus", "1"]
    assert Path(seen["cwd"]) == run_dir


def test_mounts_are_deduplicated():
    assert runtime._mounts(["/a/b", "/a", "/a/b/c", "/d", "/a"]) == ["/a", "/d"]


def test_rootless_keeps_user_id(ci_cfg, monkeypatch, tmp_path):
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    cmd = runtime.wrap(["liggghts"], with_runtime(ci_cfg, runtime="podman"), cwd=tmp_path)
    assert cmd[cmd.index("--userns") + 1] == "keep-id"


def test_version_probe_runs_in_the_image(ci_cfg, monkeypatch):
    cfg = with_runtime(ci_cfg, runtime="podman")
    cmd = runtime.probe_command(["liggghts", "-h"], cfg)
    assert cmd[0] == "podman" and cmd[-3:] == [runtime.DEFAULT_IMAGE, "liggghts", "-h"]
    assert runtime.probe_command(["liggghts", "-h"], ci_cfg) == ["liggghts", "-h"]


def test_preflight_needs_podman_not_the_solvers(ci_cfg):
    cfg = with_runtime(ci_cfg, runtime="podman")
    assert preflight.tools_needed(["dem_run", "fem_solve", "bridge_regrid"], cfg) == {"podman": ["dem_run", "fem_solve"]}
    assert set(preflight.tools_needed(["dem_run", "fem_solve"], ci_cfg)) == {"liggghts", "FreeFem++"}
    problems = preflight.missing_tools(["dem_run"], cfg, path=str(Path("/nonexistent")))
    assert problems and "software.runtime: host" in problems[0]


@pytest.mark.parametrize("env, resources, want", [
    ({}, {}, (1, "threads")),
    ({}, {"tasks": 4}, (4, "resources.tasks")),
    ({"SLURM_NTASKS": "8"}, {"tasks": 4}, (8, "SLURM_NTASKS")),
    ({"SLURM_NTASKS": ""}, {}, (1, "threads")),
])
def test_mpi_processes_follow_the_allocation(env, resources, want):
    assert dem_run.mpi_processes(1, resources, env) == want


def test_mpi_processes_reads_snakemake_resources_objects():
    class Resources:          # snakemake's Resources: attributes
        tasks = 2
        _cores = 1
    assert dem_run.mpi_processes(1, Resources(), {}) == (2, "resources.tasks")
    assert dem_run.mpi_processes(3, object(), {}) == (3, "threads")


def test_every_rule_has_the_container_directive():
    for smk in (REPO_ROOT / "rules").glob("*.smk"):
        text = smk.read_text()
        assert text.count('conda:\n        "../envs/rollsim.yaml"') == text.count("container:\n        CONTAINER"), smk


def test_slurm_mpi_environment_rebuilt_for_mpirun():
    """The Slurm executor strips SLURM_* but the job id; mpirun needs the node list and tasks."""
    assert dem_run.slurm_mpi_environment(2, {}) == {}                                   # not in Slurm
    assert dem_run.slurm_mpi_environment(1, {"SLURM_JOB_ID": "7"}) == {}                # no mpirun
    assert dem_run.slurm_mpi_environment(2, {"SLURM_JOB_ID": "7", "SLURM_NODELIST": "n1"}) == {}
    line = "JobId=7 JobName=x NumNodes=2 NumCPUs=8 NumTasks=8 CPUs/Task=1 NodeList=n[1-2] BatchHost=n1"
    env = dem_run.slurm_mpi_environment(8, {"SLURM_JOB_ID": "7"}, query=lambda job: line)
    assert env["SLURM_NODELIST"] == "n[1-2]" and env["SLURM_TASKS_PER_NODE"] == "4(x2)"
    assert env["SLURM_NNODES"] == "2" and env["SLURM_NTASKS"] == "8"
    env = dem_run.slurm_mpi_environment(2, {"SLURM_JOB_ID": "7"}, query=lambda job: "")   # scontrol failed
    assert env["SLURM_TASKS_PER_NODE"] == "2" and env["SLURM_NNODES"] == "1"
