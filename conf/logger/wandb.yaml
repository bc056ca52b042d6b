# Weights & Biases through TorchRL's WandbLogger (pip install -e ".[wandb]"); files in RUN/wandb/.
# A resumed run continues the same W&B run (its id is in the checkpoint).
name: wandb
project: ahc
# W&B team or user; null: the default entity of the logged-in account.
entity: null
# online: streams to the W&B server (after `wandb login`); offline: writes RUN/wandb/ only, no
# network needed (`wandb sync RUN/wandb/offline-run-*` uploads it later).
mode: online
