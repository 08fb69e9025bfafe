"""The tune: an Optuna search of the learning rate and hidden size per cell (`python -m countgrid.tune`)."""

