"""countgrid: declarative experiment grids for neuro-robotics models of learning to count with gestures.

Data flows one way, and the packages are stacked in its order (docs/contributing.md#the-stack): config
(conf/, countgrid.config) -> grid of cells (countgrid.runs.grid) -> trained repetitions (countgrid.runs,
on countgrid.engines and countgrid.model) -> scores (countgrid.model.scoring) -> statistics -> report
(countgrid.report). The gesture signal comes from countgrid.robot; the searches are countgrid.tune and
countgrid.fit.
"""
