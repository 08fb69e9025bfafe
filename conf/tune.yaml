# Root config of `python -m countgrid.tune`: the training config, the search space (conf/search/) and
# the search's own keys. Optuna search of learning rate and hidden size per cell (docs/search.md).
defaults:
  - config
  - countgrid_tune_schema    # the run's schema with the search's own keys (countgrid/schema.py)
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
      The search's own keys (conf/tune.yaml; the search space conf/search/lr_hidden.yaml):
        tune.cells=[c1,c2]              cells of the study to search; null = all without pre-training
        tune.rule=per_cell|shared       one Optuna study per cell | one shared choice (the paper's rule)
        tune.storage=URL                an Optuna storage URL; null = outputs/optuna/study<name>.journal
        tune.n_jobs=2                   worker processes sharing the storage
        tune.output=DIR                 folder of the best values (tuned*.yaml); null = sweeps/hparams
        search.trials=20                trials added per run (a rerun adds more to the same study)
        search.lr.low=1e-4 search.lr.high=0.05 search.lr.log=true   the learning rate's range
        search.hidden.low=16 search.hidden.high=128 search.hidden.step=4   the hidden size's range
        search.repetitions=3            repetitions per trial, trained as one population
        search.sub_epochs=null          a trial's training length; null = train.sub_epochs
        search.validation_sets=10       validation sub-epochs a trial is scored on (never the test sets)
        search.report_every=2000        sub-epochs between intermediate scores, for the pruner
        search.sampler.name=TPESampler search.sampler.seed=0   Optuna's sampler and its arguments
        search.pruner.name=MedianPruner search.pruner.n_startup_trials=5 search.pruner.n_warmup_steps=1
                                        Optuna's pruner and its arguments
      The best values go to sweeps/hparams/; a study run picks them up with hparams=tuned (or tuned_shared).
      Every training key of countgrid (python -m countgrid --help) applies to the trials too.
