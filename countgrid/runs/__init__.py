"""A run: the grid of cells a config describes (grid), what trains a network and its key in the store
(keys, training), the repetitions planned into populations (planning), trained, reused and scored (runner)
with what the store had and was given kept in a ledger (ledger), on local workers or a dask cluster
(parallel, cluster_logs), what produced them (provenance), and the run folder they are written to and read
back from (folder)."""
