"""Stand-in: mjlab points mediapy at ffmpeg on import; the benchmark records no video."""


def get_ffmpeg_exe():
    return "ffmpeg"
