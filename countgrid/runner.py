"""Deprecated: countgrid.runner is countgrid.runs.runner since 0.5.0 (its planning: countgrid.runs.planning,
its store bookkeeping: countgrid.runs.ledger); this path goes in 0.6.0."""

from countgrid._moved import moved

moved(__name__, "countgrid.runs.runner", "countgrid.runs.planning", "countgrid.runs.ledger")
