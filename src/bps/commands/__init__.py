"""The commands of `bps`, one module per kind: running, inspecting, grids of runs. Only they
and `bps.cli` print."""
