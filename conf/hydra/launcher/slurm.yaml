# A sweep on a SLURM cluster, one job per run (hydra-submitit-launcher; docs/sweeps.md, "Cluster"):
#   python train.py -m sweep=exp1 trainer=gpu hydra/launcher=slurm hydra.launcher.partition=gpu
# Every key of submitit_slurm can be set the same way (hydra.launcher.KEY=...); these are the ones a run needs.
defaults:
  - submitit_slurm

partition: null  # the SLURM partition (sbatch --partition); null = the cluster's default
timeout_min: 240  # wall-clock limit per job (sbatch --time); a face model's 50-epoch run takes about 1 h on one GPU
gpus_per_node: 1  # GPUs per job (trainer=gpu uses one; trainer=gpu_ddp trainer.devices=N needs N here and in tasks_per_node)
tasks_per_node: 1  # processes per job: 1, or N for trainer=gpu_ddp (Lightning reads SLURM's task ranks)
cpus_per_task: 8  # data loading and the input transform (data.num_workers)
mem_gb: 32  # host memory per job
array_parallelism: 64  # at most this many runs of the sweep at once
max_num_timeout: 0  # a job that hits timeout_min is not requeued: rerun the sweep (it redoes what did not finish)
additional_parameters: {}  # any other sbatch option, e.g. {account: myproject, qos: normal}
