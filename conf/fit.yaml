# Root config of `python -m countgrid.fit`: the training config, the space of open choices (conf/fit/)
# and the search's own keys (docs/fit.md). Every key of countgrid (python -m countgrid --help) applies to
# every trial's runs too (repetitions, store, n_jobs ...); +study is the fit's to choose.
defaults:
  - config
  - countgrid_fit_schema     # the run's schema with the fit's own keys (countgrid/config/schema.py)
  - fit: catalogue           # the space: conf/fit/catalogue.yaml (every dimension), scoring.yaml (rescoring only)
  - _self_

fit:
  split: fixed        # fixed: fit on fit.fit_on, judged on fit.held_out | leave_one_table_out: three folds,
                      # each holding out one of Tables I, II, III and fitted on the other two
  fit_on: [I]         # the published values the objective sees: tables (I, II, III) or single values by the
                      # name a report's fidelity table gives them ("base L_1A counting")
  held_out: [II, III] # the published values that judge the chosen trial, never seen by the search; a value the
                      # paper prints twice (Study 2 stay's No cells and Stage 1B are Table I's) counts once, fitted
  mode: search        # search: Optuna over the space | screen: each candidate alone against the spec reading |
                      # screen_then_search: a screen, then a search over the candidates that beat the spec reading
                      # (an objective below the spec reading's at every seed of fit.seeds)
  judge: every        # every: each trial runs the split's every run and is judged on the held-out values too |
                      # chosen: a trial runs what its fitted values need; the held-out values are made for each
                      # fold's chosen trial, each screened candidate that beats the spec reading at every seed,
                      # and the readings alone (a trial not judged trains Study 1 alone: a third of the cost)
  only: null          # the dimensions of the space to use (a list of keys); null = all
  penalty: 2.0        # added to the fitted distance per dimension moved off the spec reading (2: Akaike's criterion)
  distance: means     # the objective's distance: means (the sum of squared Welch t) | means_and_spreads (plus the
                      # spread distance, the sum of squared log SD ratio z: a wider spread no longer comes closer)
  grid_limit: 64      # a space with at most this many combinations is searched whole (Optuna's grid sampler)
  trials: 50          # trials of a larger space (a seeded TPE)
  seed: 0             # the samplers' seed
  seeds: null         # the run seeds every trial is trained and judged at, e.g. [0,1,2]: each figure (the
                      # objective's distance, the counts) is then the mean over them, so that a choice is told
                      # from a new draw (docs/fit.md); null = the run's own seed (the key seed) alone
  storage: null       # an Optuna storage URL, or a journal file; null = outputs/optuna/fit-<space>.journal

hydra:
  job:
    name: countgrid-fit
  run:
    dir: outputs/fit/${now:%Y-%m-%d}/${now:%H-%M-%S}
  help:
    app_name: countgrid-fit
    header: |
      countgrid-fit: which reading explains the paper: its open choices searched, fitted on some published values
      and judged on the others.
      python -m countgrid.fit [fit=catalogue|scoring] [fit.<key>=...] [any key of countgrid --help]
    footer: |
      fit=catalogue|scoring names the space (conf/fit/); fit.split, fit.fit_on and fit.held_out the split; fit.mode
      the search. Writes fit.csv, fit.md, fit.png and fit.json in outputs/fit/<date>/<time>/ (docs/fit.md).
    template: |
      ${hydra.help.header}
      == Config groups (group=option) ==
      ${countgrid_help:groups}

      == Keys (key=value as this command line composes it, (type) and meaning) ==
      ${countgrid_help:keys}

      ${hydra.help.footer}
