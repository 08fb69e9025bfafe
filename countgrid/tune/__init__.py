"""The tune: an Optuna search of the learning rate and hidden size per cell (`python -m countgrid.tune`)."""


def __getattr__(name: str):
    # the `countgrid-tune` script of an install made before 0.5.0 runs countgrid.tune:main (countgrid._moved)
    from countgrid._moved import forward

    return forward(__name__, ("countgrid.tune.__main__",), name, frozenset({"main"}))
