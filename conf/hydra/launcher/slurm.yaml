# @package hydra.launcher
# SLURM through Hydra's submitit launcher: `python -m countgrid -m hydra/launcher=slurm ...`.
# Each job runs one grid on one node with `cpus_per_task` cores (set n_jobs to match); searches share
# one Optuna storage (tune.storage=postgresql://...) so workers on several nodes add to the same studies.
defaults:
  - submitit_slurm

partition: ${oc.env:COUNTGRID_PARTITION,compute}   # your cluster's partition
timeout_min: 240
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
array_parallelism: 64
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
