"""The fit: a search over readings of the paper, each trial a set of the catalogue's choices judged by
its distance to the published values (`python -m countgrid.fit`): the search (search), the choices it
searches (space), a trial's values and their judging (evaluations), the runs of the paper a trial needs
(trial), the fitted and held-out values (folds), and fit.md (report)."""

