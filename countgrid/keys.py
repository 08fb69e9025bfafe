"""Deprecated: countgrid.keys is countgrid.runs.keys since 0.5.0 (run_keys: countgrid.runs.grid,
REFERENCE_DIGITS: countgrid.store.records); this path goes in 0.6.0."""

from countgrid._moved import moved

moved(__name__, "countgrid.runs.keys", "countgrid.runs.grid", "countgrid.store.records")
