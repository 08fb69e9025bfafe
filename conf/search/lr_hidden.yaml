# Search space of `python -m countgrid.tune` (config group `search`, e.g. search.trials=5 on the command line).
lr: {low: 1.0e-4, high: 5.0e-2, log: true}   # log-uniform
hidden: {low: 16, high: 128, step: 4}        # integer range
trials: 20              # trials added per run of the command (a rerun adds more to the same study)
repetitions: 3          # repetitions per trial, trained as one population
sub_epochs: null        # null: train.sub_epochs
validation_sets: 10     # from the validation stream, never the test sets
report_every: 2000      # sub-epochs between intermediate validation scores (for pruning)
sampler: {name: TPESampler, seed: 0}
pruner: {name: MedianPruner, n_startup_trials: 5, n_warmup_steps: 1}
