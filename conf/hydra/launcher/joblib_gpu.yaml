# @package hydra
# Local sweep jobs in parallel, each pinned to its own GPU(s):
#   ahc train -m hydra/launcher=joblib_gpu seed=0,1,2,3
#   ahc ablate paper hydra/launcher=joblib_gpu            # 9 jobs over this node's GPUs
#   ahc train -m hydra/launcher=joblib_gpu hydra.callbacks.pin_gpus.gpus_per_job=2 distributed=true seed=0,1
#   ahc ablate paper hydra/launcher=joblib_gpu hydra.callbacks.pin_gpus.gpus_per_job=0.5  # 2 jobs per GPU
# joblib (loky) runs the jobs in worker processes; the pin_gpus callback (ahc/sweep.py) gives
# each worker a GPU slot of its own before the job touches CUDA and sets CUDA_VISIBLE_DEVICES to
# it: slots are per worker, not per job number, because a worker's CUDA context stays on the GPU
# its first job used. Slot i = gpus[i*k:(i+1)*k] with k = gpus_per_job; a job with k > 1 GPUs
# trains on all of them with distributed=true.
defaults:
  - joblib@launcher
launcher:
  # As many jobs at once as there are slots (one per GPU by default).
  n_jobs: ${ahc_gpu_slots:${hydra.callbacks.pin_gpus.gpus},${hydra.callbacks.pin_gpus.gpus_per_job},${hydra.callbacks.pin_gpus.mps}}
callbacks:
  pin_gpus:
    _target_: ahc.sweep.PinGpus
    # GPU ids to hand out; null: CUDA_VISIBLE_DEVICES of the launching shell, else every device.
    gpus: null
    # GPUs per job; 1/m (0.5, 0.33, ...) puts m jobs on each GPU. It pays only under CUDA MPS
    # (docs/benchmarks.md, "Jobs sharing a GPU").
    gpus_per_job: 1
    # CUDA MPS where jobs share a GPU: auto starts its control daemon unless one runs (and stops
    # it after the sweep), warning if it cannot; false: never.
    mps: auto
