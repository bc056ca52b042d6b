"""Stand-in: mjlab sets mediapy's ffmpeg on import; the benchmark records no video."""


def set_ffmpeg(path):
    pass


def __getattr__(name):
    raise ImportError(f"mediapy.{name}: a stand-in (benchmarks/device/mjlab.sh); install mediapy to use it")
