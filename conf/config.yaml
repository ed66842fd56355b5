# The root of the config tree. `catalyst config STAGE` shows the part a stage reads.
defaults:
  - robot: yaw_pitch_pitch
  - plant: default
  - sensing: gaussian   # gaussian | encoder: how collect and evaluate measure the joints
  - stage1: default
  - collect: default
  - train: default
  # after train and stage1: trajectory=catalyst_plus overrides both groups for its own jobs
  - trajectory: catalyst
  - evaluate: case1
  - diagnose: default
  - table: default
  - models: default   # the models table of experiment=extended; no paper stage reads it
  - regimes: default  # the regime study of experiment=regimes; no paper stage reads it
  - launcher: local  # where the graph runs; no stage reads it (docs/cluster.md)
  - _self_
  - experiment: paper
  # Family-specific sizes of an experiment (e.g. sizes/tiny_catalyst.yaml), when it has them.
  - optional sizes@trajectory: ${experiment}_${trajectory}

seed: 0            # one run: trajectory optimiser starts, baseline draws, plant noise, EM init
seeds: [0, 1, 2]   # the reproduction (tables, `catalyst reproduce`) runs every seed
n_jobs: 2          # joblib workers for sweeps, the Stage 1 sweep over C and the reproduction
dataset: null      # an imported dataset's id (catalyst import-dataset): collect reads it, not the plant
dataset_cutoff_hz: 20.0  # Hz; an imported log without qd or qdd gets them from q, low-passed here
report: paper      # what `catalyst reproduce` builds: paper (Tables I, II) | extended (models table) | regimes
