"""The command line and its runtime: argument parsing, terminal progress, JAX set-up."""
