"""The demo sweep (``gearatlas demo``); the same text as ``examples/demo.toml``."""

DEMO_SPEC = """\
# The demo sweep: the default gear6dof model, bearing support stiffness by mesh frequency.
# About a minute on 2 cores:  gearatlas submit examples/demo.toml
[sweep]
name = "demo"
model = "gear6dof"
store = "atlas.zarr"

[sweep.axes]
support_stiffness = { start = 1e8, stop = 1e10, num = 40, spacing = "log" }
mesh_frequency = { start = 0.3, stop = 2.5, num = 120 }

[sweep.params]          # fixed overrides of the model defaults
friction = 0.05

[sweep.integration]
steps_per_period = 256
transient_periods = 500
sample_periods = 256

[sweep.chunks]
support_stiffness = 8
mesh_frequency = 24
"""
