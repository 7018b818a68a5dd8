"""Learning curves, tables and figures from run folders."""
