"""Experiments that make a figure of their own (they run methods, unlike `bps.report`)."""
