# countgrid's root config. Every key here is a documented default (see README.md, "Configuration").
# A run without +study trains one cell: the selected condition with model.hidden and model.lr.
defaults:
  - condition: c1
  - gesture_pad: stay
  - robot: icub
  - optional hparams: null   # hparams=tuned | tuned_shared: what `python -m countgrid.tune` found (sweeps/hparams/)
  - search: lr_hidden        # the search space of `python -m countgrid.tune` (sweeps/search/)
  - _self_
  # reading=spec | inferred: how the paper's open questions (SPEC section 8) are answered; after _self_
  # so that a reading's keys replace the defaults below (command-line overrides still win)
  - reading: spec

seed: 0               # master seed: repetition k of cell c draws everything from (seed, c, k)
repetitions: 15       # independent trainings per cell
test_sets: 50         # test sub-epochs per repetition (their own seeded stream)
n_jobs: 2             # joblib worker processes; each runs with one torch thread
store: outputs/store.sqlite   # results store (relative to where you run): finished repetitions are
                              # reused by any later run with the same settings; null = keep nothing

model:
  hidden: 68          # hidden units (cells of a study may set their own)
  lr: 0.005           # Adam learning rate (cells of a study may set their own)
  hidden_activation: sigmoid   # sigmoid (SPEC) | tanh
  loop_feed: output   # Jordan loop input at step t: the network's own gesture output at t-1 (output),
                      # or the gesture target at t-1 (target: teacher forcing)

train:
  sub_epochs: 20000   # Adam steps; one fresh 22-sequence sub-epoch each
  steps: 12           # time steps per sequence
  max_objects: 10     # sequences for n = 0..max_objects objects
  locations: 20       # visual locations (must match the gesture table)
  adam_betas: [0.9, 0.999]
  adam_eps: 1.0e-8
  dtype: float32      # float32 | float64
  engine: compiled    # compiled: the hand-written population pass, its recurrent core and Adam compiled
                      # from C++ on first use (fastest; float32; needs g++ or $CXX) | backprop: the same
                      # pass in torch (any dtype) | autograd: model.forward + torch.autograd (the check)
  chunk: 500          # sub-epochs of data drawn per vectorised draw (does not change the numbers)
  max_population: 15  # repetitions trained together as one batched population per joblib task

scoring:
  word_threshold: 0.5 # a number unit must exceed this to count as a spoken word
  gesture_window: n_plus_1   # the steps a sequence's gesture score counts: n_plus_1 (the first n+1, SPEC) |
                             # pointing (those of the first n+1 whose target is a location: the home step
                             # is not scored under base) | n (the first n) | all (every step)

gestures:
  table: null         # CSV of gesture prototypes; null = the shipped robot table countgrid/robot/postures.csv
  scale: 1.0          # the table's PCA scores multiplied by this factor (inputs, targets, loop start and the
                      # scoring prototypes alike); a sensitivity of SPEC section 8, not a reading

# The learning rate of a Study 2 cell, by what it was pre-trained with: a name from the study's
# `stage2.rates` (conf/study/2.yaml: stage2 = the Stage 2 rate, 0.001; no_pretraining = the "No" cells'
# rate, model.lr). Unused by studies without pre-training.
pretrained_lr:
  recite: stage2      # cells pre-trained with Stage 1A only
  point: stage2       # cells pre-trained with Stage 1B only
  both: stage2        # cells pre-trained with both stages

# `python -m countgrid.tune`: Optuna search of learning rate and hidden size per cell (see README).
tune:
  cells: null         # cells of the study to search; null = all (cells with pre-training are skipped)
  rule: per_cell      # per_cell: one Optuna study per cell | shared: one study, the mean over cells (the paper's rule)
  storage: null       # an Optuna storage URL (e.g. postgresql://... on a cluster); null = a JournalStorage
                      # file outputs/optuna/study<name>.journal (several processes on one machine)
  n_jobs: ${n_jobs}   # worker processes sharing the storage
  output: null        # folder for the best values (hparams/tuned*.yaml); null = the project's sweeps/hparams

hydra:
  searchpath:
    - file://${countgrid_root:}/sweeps   # the searches' results (sweeps/hparams/) are config options
  job:
    chdir: false
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
