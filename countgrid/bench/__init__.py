"""The benchmark's modes (`python -m countgrid.bench`): training speed against a plain reference
(speed), the visual maps' cost (visual_cost), the fit's trial (fit_speed), workers and clusters (scaling),
and how long commands take to start (startup)."""


def __getattr__(name: str):
    # the `countgrid-bench` script of an install made before 0.5.0 runs countgrid.bench:main (countgrid._moved)
    from countgrid._moved import forward

    return forward(__name__, ("countgrid.bench.__main__",), name, frozenset({"main"}))
