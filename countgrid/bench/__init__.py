"""The benchmark's modes (`python -m countgrid.bench`): training speed against a plain reference
(speed), the visual maps' cost (visual_cost), the fit's trial (fit_speed), workers and clusters (scaling),
and how long commands take to start (startup)."""

