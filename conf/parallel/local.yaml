# parallel=local (the default): joblib's worker processes on this machine, n_jobs of them, one torch thread each.
backend: local
