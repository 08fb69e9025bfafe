# parallel=local (the default): joblib's worker processes on this machine, n_jobs of them, one torch thread each (parallel=dask: a dask.distributed cluster's workers, conf/parallel/dask.yaml).
backend: local   # local: joblib's workers on this machine | dask: a dask.distributed cluster's (parallel=dask)
