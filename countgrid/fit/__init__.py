"""The fit: a search over readings of the paper, each trial a set of the catalogue's choices judged by
its distance to the published values (`python -m countgrid.fit`): the search (search), the choices it
searches (space), a trial's values and their judging (evaluations), the runs of the paper a trial needs
(trial), the fitted and held-out values (folds), and fit.md (report)."""


def __getattr__(name: str):
    # the `countgrid-fit` script of an install made before 0.5.0 runs countgrid.fit:main (countgrid._moved)
    from countgrid._moved import forward

    return forward(__name__, ("countgrid.fit.__main__",), name, frozenset({"main"}))
