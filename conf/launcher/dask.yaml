# Dask distributed: a LocalCluster of n_jobs single-thread worker processes, or a running
# scheduler (launcher.address=tcp://host:8786 or launcher.scheduler_file=/shared/scheduler.json).
# No stage reads this group: a launcher never changes a key.
name: dask
retries: 2           # worker deaths per task (the scheduler's allowed-failures) and task retries
address: null
scheduler_file: null
