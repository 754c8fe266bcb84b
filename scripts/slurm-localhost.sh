#!/usr/bin/env bash
# The ci scene through the Slurm profile (profiles/slurm) on a one-node Slurm on this machine:
#   1. installs munge + slurm-wlm from Debian if missing (root, apt-get),
#   2. writes a private slurm.conf for this host under $SLURM_DIR (SLURM_CONF points every Slurm
#      command and daemon at it; /etc/slurm is not touched), starts munged (unless one runs),
#      slurmctld and slurmd,
#   3. runs the ci scene locally into $OUT/local (skipped when up to date, or REFERENCE given) and
#      through the executor into $OUT/slurm, both with TASKS MPI ranks for the DEM
#      (dem.mpi_processes locally, the profile's `tasks` resource on Slurm),
#   4. compares the key outputs (DEM, bridge, FEM, ribbon) of the two runs, prints the job list
#      (squeue while the jobs age out, the jobcomp log: accounting is off, there is no slurmdbd),
#   5. stops the daemons it started (by pid).
#   scripts/slurm-localhost.sh [OUT]       # default OUT=/var/tmp/rollsim-slurm-ci
# Environment: PYTHON (venv with snakemake + snakemake-executor-plugin-slurm; default
# <repo>/.venv/bin/python), SLURM_DIR (default $OUT/slurm-state), KEEP_SLURM=1 leaves Slurm running,
# RUN_WORKFLOW=0 skips step 3 (compares and checks the results of an earlier run), MPI_CHECK=1 adds a 2-rank DEM (0.02 s of the ci scene) in a job with the executor's stripped
# environment, TASKS (DEM MPI ranks, default 2 as the profile; on a 2-core VM 2 ranks make the ci DEM ~3x slower),
# REFERENCE (an existing local results/ci folder of the same config to compare with, e.g. the host run
# of scripts/podman-ci.sh for TASKS=1; waited for if still running).
# Takes about 2 x 4 min on an idle 2-core VM with TASKS=1 (local run, Slurm run).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$(realpath -m "${1:-/var/tmp/rollsim-slurm-ci}")"
PYTHON="${PYTHON:-$repo/.venv/bin/python}"
SLURM_DIR="$(realpath -m "${SLURM_DIR:-$OUT/slurm-state}")"
NICE=(nice -n 19 ionice -c3)
export PYTHONPATH="$repo${PYTHONPATH:+:$PYTHONPATH}"
say() { echo "slurm-localhost: $*"; }

# ---- 1. packages
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  [[ "$(id -u)" == 0 ]] || { say "needs root to install munge slurm-wlm (apt-get)"; exit 1; }
  say "installing munge slurm-wlm"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${NICE[@]}" apt-get install -y -qq munge slurm-wlm >/dev/null
fi
"$PYTHON" -c "import snakemake_executor_plugin_slurm" 2>/dev/null || {
  say "snakemake-executor-plugin-slurm missing in $PYTHON: pip install -r envs/requirements.txt -c envs/requirements.lock"; exit 1; }

# ---- 2. configuration and daemons
mkdir -p "$SLURM_DIR"/{state,spool} "$OUT"
host="$(hostname -s)"
# this node as slurmd sees it, memory reduced by 10 % for the OS and the other users of the machine
node="$(slurmd -C | head -1)"
cpus="$(sed -n 's/.*CPUs=\([0-9]*\).*/\1/p' <<<"$node")"
mem="$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$node")"
mem=$(( mem * 9 / 10 ))
export SLURM_CONF="$SLURM_DIR/slurm.conf"
# The executor removes SLURM_CONF (every SLURM_* but the job id) from a job's environment, so the
# commands inside a job look in /etc/slurm: link the file there unless the host has its own.
etc_link=""
if [[ ! -e /etc/slurm/slurm.conf ]]; then
  mkdir -p /etc/slurm && ln -s "$SLURM_CONF" /etc/slurm/slurm.conf && etc_link=/etc/slurm/slurm.conf
fi
cat > "$SLURM_CONF" <<CONF
# one-node Slurm for scripts/slurm-localhost.sh (rollsim); generated, do not edit
ClusterName=rollsim-localhost
SlurmctldHost=$host
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$SLURM_DIR/state
SlurmdSpoolDir=$SLURM_DIR/spool
SlurmctldPidFile=$SLURM_DIR/slurmctld.pid
SlurmdPidFile=$SLURM_DIR/slurmd.pid
SlurmctldLogFile=$SLURM_DIR/slurmctld.log
SlurmdLogFile=$SLURM_DIR/slurmd.log
# no cgroups in a container host: process tracking by /proc, no task confinement
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
# no slurmdbd: no accounting (sacct has nothing), the job list goes to the jobcomp text log
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc=$SLURM_DIR/jobcomp.log
# finished jobs stay in squeue for 10 min: the executor's status command is squeue
MinJobAge=600
ReturnToService=2
SlurmdTimeout=60
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF

started=()
if ! pgrep -x munged >/dev/null; then
  install -d -o munge -g munge -m 0755 /run/munge
  [[ -s /etc/munge/munge.key ]] || { mungekey --create 2>/dev/null || /usr/sbin/create-munge-key -f; }
  runuser -u munge -- /usr/sbin/munged          # daemonizes; its pid is in /run/munge/munged.pid
  for i in $(seq 10); do [[ -s /run/munge/munged.pid ]] && break; sleep 0.5; done
  started+=("munged:$(cat /run/munge/munged.pid)")
fi
munge -n | unmunge >/dev/null || { say "munge does not work"; exit 1; }
for pidfile in "$SLURM_DIR"/slurmctld.pid "$SLURM_DIR"/slurmd.pid; do    # a previous run of this script
  [[ -s "$pidfile" ]] && kill "$(cat "$pidfile")" 2>/dev/null && sleep 2 || true
done
slurmctld -c -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
sleep 3
started+=("slurmctld:$(cat "$SLURM_DIR/slurmctld.pid")" "slurmd:$(cat "$SLURM_DIR/slurmd.pid")")
stop() {
  [[ "${KEEP_SLURM:-0}" == 1 ]] && { say "Slurm left running (SLURM_CONF=$SLURM_CONF): ${started[*]}"; return; }
  [[ -n "$etc_link" && -L "$etc_link" ]] && rm -f "$etc_link"
  for entry in "${started[@]}"; do
    say "stopping ${entry%%:*} (pid ${entry##*:})"
    kill "${entry##*:}" 2>/dev/null || true
  done
}
trap stop EXIT
for i in $(seq 30); do
  sinfo -h -o "%t" 2>/dev/null | grep -q idle && break
  scontrol update nodename="$host" state=resume 2>/dev/null || true
  sleep 2
done
sinfo
say "test job: $(srun -N1 -n1 hostname)"

# ---- 3. the ci scene, locally and through the executor
TASKS="${TASKS:-2}"
ref="${REFERENCE:-$OUT/local/results/ci}"
if [[ "${RUN_WORKFLOW:-1}" == 1 ]]; then   # (not indented: a here-document inside)
printf 'dem: {mpi_processes: %s}\n' "$TASKS" > "$OUT/mpi.yaml"
common=(-s "$repo/Snakefile" --configfile "$repo/config/scenes/ci.yaml" "$OUT/mpi.yaml" --printshellcmds)
t_local=0
if [[ -n "${REFERENCE:-}" ]]; then
  ref="$(realpath -m "$REFERENCE")"
else
  ref="$OUT/local/results/ci"
  t0=$(date +%s)
  "${NICE[@]}" "$PYTHON" -m snakemake "${common[@]}" --directory "$OUT/local" --cores 2 > "$OUT/local.log" 2>&1 \
    || { say "local run failed, see $OUT/local.log"; exit 1; }
  t_local=$(( $(date +%s) - t0 ))
fi
t0=$(date +%s)
# the profile with the DEM's tasks = TASKS (a --set-resources on the command line would replace
# the profile's whole set-resources, `mpi` included, not add to it); TASKS=1 drops `mpi`, which the
# executor refuses for one task, so the DEM runs as a plain job step (LIGGGHTS without mpirun)
mkdir -p "$OUT/profile"
"$PYTHON" - "$repo/profiles/slurm/config.yaml" "$OUT/profile/config.yaml" "$TASKS" <<'PY'
import sys, yaml
cfg = yaml.safe_load(open(sys.argv[1]))
dem = cfg["set-resources"]["dem_run"]
dem["tasks"] = int(sys.argv[3])
if dem["tasks"] == 1:    # the executor refuses an `mpi` job with one task: a plain job (srun -n1)
    dem.pop("mpi", None)
yaml.safe_dump(cfg, open(sys.argv[2], "w"), sort_keys=False)
PY
"${NICE[@]}" "$PYTHON" -m snakemake "${common[@]}" --directory "$OUT/slurm" --profile "$OUT/profile" \
  --slurm-no-account --slurm-status-command squeue --jobs 2 > "$OUT/slurm.log" 2>&1 \
  || { say "Slurm run failed, see $OUT/slurm.log and $OUT/slurm/.snakemake/slurm_logs"; exit 1; }
t_slurm=$(( $(date +%s) - t0 ))
say "wall time: Slurm run $t_slurm s; local run $t_local s (0: REFERENCE or already done)"
for i in $(seq 360); do [[ -s "$ref/ribbon/ribbon_map.csv" && -s "$ref/fem/summary.json" ]] && break
  (( i == 1 )) && say "waiting for the reference run in $ref"; sleep 10; done
fi

# ---- 4. outputs and job list
grep -h "MPI process" "$OUT/slurm/results/ci/logs/dem_run.log" | tail -1 || true
"$PYTHON" "$repo/scripts/compare_results.py" "$ref" "$OUT/slurm/results/ci" --json "$OUT/compare.json" \
  --require-same "dem/throughput.csv" "dem/counts.csv" "dem/slab/*" "bridge/*" "fem/summary.json" "ribbon/*" \
  && say "key outputs identical to the local run (bytes, or every number apart from timings)" || say "key outputs DIFFER from the local run (see above)"
say "squeue (finished jobs stay listed for MinJobAge = 600 s):"
squeue -t all -o "%.8i %.40j %.10T %.10M %.4C %.6D %R" || true
say "job completion log ($SLURM_DIR/jobcomp.log):"
awk '{for (i = 1; i <= NF; i++) if ($i ~ /^(JobId|Name|JobState|StartTime|EndTime|ProcCnt|NodeCnt)=/) printf "%s ", $i; print ""}' \
  "$SLURM_DIR/jobcomp.log" | tee "$OUT/jobs.txt"
sacct >/dev/null 2>&1 || say "(sacct: no accounting storage, as configured)"

# ---- optional: mpirun -np 2 in a Slurm job whose environment is stripped as the executor does it
# (every SLURM_* but the job id removed): a 0.02 s DEM of the ci scene with 2 ranks
if [[ "${MPI_CHECK:-0}" == 1 ]]; then
  chk="$OUT/mpi-check"; rm -rf "$chk"; mkdir -p "$chk"
  jid=$(sbatch --parsable -n 2 -c 1 -J rollsim-mpi-check -o "$chk/job.log" --chdir "$chk" --wrap \
    "for v in \$(env | grep -o '^SLURM_[A-Z_]*'); do case \$v in SLURM_JOB_ID|SLURM_JOBID) ;; *) unset \$v;; esac; done;
     PYTHONPATH=$repo $PYTHON -m workflow_scripts.dem.run --scene ci --np 2 --end-time 0.02 \
       --geometry $OUT/slurm/results/ci/geometry --work work --out out")
  while squeue -h -j "$jid" 2>/dev/null | grep -q .; do sleep 5; done
  grep -h "Slurm job without\|mpirun\|done, wall\|dem: .*Error\|failed" "$chk/job.log" | cut -c1-300
  grep -q "done, wall" "$chk/job.log" && say "MPI check: 2 ranks under Slurm ran" || say "MPI check FAILED, see $chk/job.log"
fi
