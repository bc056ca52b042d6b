"""`ahc`'s Hydra config (shipped as ``ahc.conf``). Hydra imports this package wherever it reads
conf/, so the groups declared in code (dataclasses in Hydra's ConfigStore) are registered here."""

from ahc.config import load_config_modules

load_config_modules()
