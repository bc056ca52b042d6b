"""Stand-in: the benchmark logs to TensorBoard; mjlab's runner reads `wandb.run` only under wandb."""

run = None


def __getattr__(name):
    raise ImportError(f"wandb.{name}: a stand-in (benchmarks/device/mjlab.sh); install wandb to use it")
