# One payload range for the whole run (uniform inside it): a control for the staged curriculum.
name: fixed
# [0, 12] kg is Table I's full span, so `fixed` sees the same masses as the last stage.
range: [0.0, 12.0]
