# Search space of `python -m countgrid.tune` (config group `search`, e.g. search.trials=5 on the command line).

lr:                     # the learning rate, one Optuna float per trial
  low: 1.0e-4           # the lowest learning rate tried
  high: 5.0e-2          # the highest learning rate tried
  log: true             # true: drawn log-uniformly between low and high
hidden:                 # the hidden size, one Optuna integer per trial
  low: 16               # the fewest hidden units tried
  high: 128             # the most hidden units tried
  step: 4               # the hidden sizes tried are low, low + step, ...
trials: 20              # trials added per run of the command (a rerun adds more to the same study)
repetitions: 3          # repetitions per trial, trained as one population
sub_epochs: null        # a trial's training length; null: train.sub_epochs
validation_sets: 10     # validation sub-epochs a trial is scored on, from the validation stream, never the test sets
report_every: 2000      # sub-epochs between intermediate validation scores (for pruning)
sampler:                # Optuna's sampler: a class of optuna.samplers and its arguments (any other key is passed on)
  name: TPESampler      # the sampler's class name in optuna.samplers (TPESampler, RandomSampler, ...)
  seed: 0               # its seed, offset per worker and per trial already in the study; null = unseeded
pruner:                 # Optuna's pruner: a class of optuna.pruners and its arguments (any other key is passed on)
  name: MedianPruner    # the pruner's class name in optuna.pruners (MedianPruner, NopPruner: no pruning, ...)
  n_startup_trials: 5   # trials that run to the end before any is pruned
  n_warmup_steps: 1     # intermediate scores of a trial before it may be pruned
