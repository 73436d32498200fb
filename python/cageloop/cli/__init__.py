"""The command line and the programs behind it: plan, view, scan, simulate, batch, serve."""
