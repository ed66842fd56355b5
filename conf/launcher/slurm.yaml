# dask-jobqueue SLURMCluster with adaptive scaling (0..max_jobs jobs). Each job runs `cores`
# single-thread worker processes that retire lifetime_margin minutes (staggered by up to
# lifetime_stagger) before the walltime, so no task is killed by SLURM mid-build.
# No stage reads this group: a launcher never changes a key.
name: slurm
retries: 2
queue: null          # sbatch -p
account: null        # sbatch -A
cores: 4             # per job, one worker process per core
memory: 16GB         # per job
walltime: "02:00:00"
max_jobs: 8
lifetime_margin: 10  # minutes before the walltime at which a worker starts to retire
lifetime_stagger: 5  # minutes of random spread, so the workers of a job do not retire at once
job_extra: []        # further #SBATCH lines, e.g. ["--constraint=skylake"]
local_directory: null  # worker scratch space on the node (e.g. $TMPDIR)
log_directory: null    # where the SLURM job logs go (default: the working directory)
