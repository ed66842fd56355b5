# The driver's machine: its own process (n_jobs=1) or a pool of n_jobs worker processes.
# No stage reads this group: a launcher never changes a key.
name: local
retries: 2         # times a node whose worker died (or that cannot see an input yet) is rerun
