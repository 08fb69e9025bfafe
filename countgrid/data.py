"""Deprecated: countgrid.data is countgrid.model.data since 0.5.0; this path goes in 0.6.0."""

from countgrid._moved import moved

moved(__name__, "countgrid.model.data")
