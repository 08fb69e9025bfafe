# Root config of `python -m countgrid.tune`: the training config, the search space (conf/search/) and
# the search's own keys. Optuna search of learning rate and hidden size per cell (docs/search.md).
defaults:
  - config
  - countgrid_tune_schema    # the run's schema with the search's own keys (countgrid/config/schema.py)
  - search: lr_hidden        # the search space (conf/search/lr_hidden.yaml; search.trials=50 etc.)
  - _self_

tune:
  cells: null         # cells of the study to search; null = all (cells with pre-training are skipped)
  rule: per_cell      # per_cell: one Optuna study per cell | shared: one study, the mean over cells (the paper's rule)
  storage: null       # an Optuna storage URL (e.g. postgresql://... on a cluster); null = a JournalStorage
                      # file outputs/optuna/study<name>.journal (several processes on one machine)
  n_jobs: ${n_jobs}   # worker processes sharing the storage
  output: null        # folder for the best values (tuned*.yaml); null = sweeps/hparams: $COUNTGRID_SWEEPS, the
                      # project's sweeps/ in a source checkout, or ./sweeps where an installed countgrid runs

hydra:
  job:
    name: countgrid-tune
  help:
    app_name: countgrid-tune
    header: |
      countgrid-tune: an Optuna search of the learning rate and hidden size, per cell of a study or one shared choice.
      python -m countgrid.tune +study=1|2 [tune.<key>=...] [search.<key>=...] [any key of countgrid --help]
    footer: |
      The best values go to sweeps/hparams/; a study run picks them up with hparams=tuned (or tuned_shared).
      Each key's whole text: docs/reference/config.md and docs/search.md.
