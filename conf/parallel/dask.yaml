# parallel=dask: the workers of a dask.distributed cluster (a LocalCluster, a scheduler at parallel.address, or SLURM jobs: parallel.cluster=slurm); needs `pip install 'countgrid[cluster]'` (docs/clusters.md).
backend: dask   # local: joblib's workers on this machine | dask: a dask.distributed cluster's (parallel=dask)
