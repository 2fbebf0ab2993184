"""Demonstration datasets: the data-family registry (`families`), the files' format (`format`),
the dataset artifact stage (`artifact`), the `dataset` subcommand (`cli`) and a synthetic
dataset for tests and benchmarks (`synthetic`)."""
