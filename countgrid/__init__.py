"""countgrid: declarative experiment grids for neuro-robotics models of learning to count with gestures.

Data flows one way: config (conf/) -> grid of cells (grid) -> trained repetitions (runner, training,
backprop with its compiled core, model, data) -> scores (scoring) -> statistics -> report. The gesture
signal comes from countgrid.robot; searches from countgrid.tune.search.
"""
