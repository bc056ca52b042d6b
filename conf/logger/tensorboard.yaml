# Scalars of every iteration as TensorBoard events in RUN/tb/ (`tensorboard --logdir runs`),
# through TorchRL's TensorboardLogger, under the field's grouped tags (Episode/rew_<term>,
# Train/mean_reward, Curriculum/…, Perf/…, Loss/…; ahc/loggers.py). metrics.csv is written
# whatever the logger.
name: tensorboard
