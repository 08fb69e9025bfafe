"""A run: the grid of cells a config describes (grid), what trains a network and its key in the store
(keys, training), the repetitions planned, trained, reused and scored (runner) on local workers or a dask
cluster (parallel, cluster_logs), and what produced them (provenance)."""
