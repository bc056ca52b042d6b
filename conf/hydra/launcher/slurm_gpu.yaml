# @package hydra.launcher
# A Slurm job per sweep job, with the GPUs of one node for it (submitit):
#   ahc ablate paper experiment=paper hydra/launcher=slurm_gpu hydra.launcher.partition=gpu
#   ahc train -m experiment=paper hydra/launcher=slurm_gpu hydra.launcher.gpus_per_node=4 \
#     distributed=true seed=0,1,2
# One Slurm task per job on one node, holding gpus_per_node GPUs: with distributed=true the job
# starts one rank per GPU Slurm gave it itself (nproc_per_node=auto counts them, torch's
# standalone rendezvous on the node), rank 0 writing the job's folder. Slurm tasks are not
# ranks here: keep tasks_per_node at 1 (ahc refuses distributed=true in a multi-task step).
defaults:
  - submitit_slurm
nodes: 1
tasks_per_node: 1
# GPUs per job (= ranks with distributed=true); 1: one GPU per job, distributed not needed.
gpus_per_node: 1
# CPU cores of the job: the simulator (sim=mujoco) and the data loading of every rank share them.
cpus_per_task: 16
timeout_min: 720
# Slurm's USR1 before the time limit; `ahc train resume=RUN` continues a job that ran out.
signal_delay_s: 120
