"""Demonstration datasets: the data-family registry (`families`), the files' format (`format`),
the dataset artifact stage (`artifact`) and the `dataset` subcommand (`cli`). The tests' synthetic
dataset is `tests/synthetic_datasets.py`."""
