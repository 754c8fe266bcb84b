# Snakemake profile for a Slurm cluster (snakemake-executor-plugin-slurm, pinned in
# envs/requirements.txt). Use:
#   snakemake --profile profiles/slurm --configfile config/scenes/<scene>.yaml
# Without it every run is local, as before (`snakemake --cores N`). docs/cluster.md explains the
# numbers; scripts/slurm-localhost.sh runs the ci scene through this profile on a one-node Slurm.
#
# Note: `--set-resources` on the command line REPLACES the whole `set-resources` below (the DEM's
# `mpi` included), it does not add to it; change a value by copying this profile.
# Sites differ: add your account and partition (or drop `slurm_partition` for the default one),
# e.g. `--default-resources slurm_account=<acct> slurm_partition=<part>` or edit below. A cluster
# without accounting (no slurmdbd) needs `--slurm-no-account --slurm-status-command squeue` (the
# localhost script passes them).
executor: slurm
jobs: 50                      # jobs queued or running at once
latency-wait: 60              # s, shared file systems show outputs late
retries: 1                    # a failed job is submitted once more (the DEM resumes from its restarts)
rerun-incomplete: true        # a job killed at the wall-time limit is rerun, not left half-written
keep-going: false
printshellcmds: true
max-jobs-per-timespan: "20/1s"

# Every job: 1 core, 2 GB, 30 min unless set below. runtime is in minutes; mem_mb in MB.
default-resources:
  runtime: 30
  mem_mb: 2000
  cpus_per_task: 1

# Per rule. Measured on the ci scene (2-core VM): every rule but dem_run and fem_solve takes
# < 1 min and < 500 MB. The DEM is an MPI job: `mpi` makes the executor start the rule without
# `srun -n1` (LIGGGHTS is started with mpirun inside the job, srun's PMI fails with Debian's
# OpenMPI), `tasks` is the number of MPI ranks (sbatch --ntasks) and workflow_scripts/dem/run.py
# runs `mpirun -np <tasks>` (it follows the allocation, not dem.mpi_processes); with tasks: 1 it
# starts LIGGGHTS alone, without the SLURM_* variables.
set-resources:
  dem_run:
    mpi: mpirun
    tasks: 2
    cpus_per_task: 1
    mem_mb: 4000
    runtime: 120
  fem_solve:
    cpus_per_task: 1
    mem_mb: 4000
    runtime: 120
  bridge_coarse_grain:
    mem_mb: 4000
    runtime: 60
  bridge_phase_average:
    mem_mb: 4000
    runtime: 60
  sweep_summary:
    runtime: 10
  provenance_record:
    runtime: 10

# The DEM rule's threads are dem.mpi_processes; on Slurm the ranks come from `tasks` above.
set-threads:
  dem_run: 1
