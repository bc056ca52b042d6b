"""Stand-in: mjlab imports scipy for rough terrain only; any use here fails loudly."""


def __getattr__(name):
    raise AttributeError(f"scipy.{name}: a stand-in (benchmarks/device/mjlab.sh); install scipy to use it")
