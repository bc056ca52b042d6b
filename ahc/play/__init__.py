"""``ahc play RUN``: a run's policy stepped live in a web browser, with its commands on sliders.

:mod:`ahc.play.session` steps the envs (no viewer), :mod:`ahc.play.scene` draws the MuJoCo
model's geoms in viser, :mod:`ahc.play.server` serves the page and runs the real-time loop.
"""
