"""Demonstration datasets: the data-family registry (`families`), the files' format (`format`) and
what every family's collector shares (`collection`). The dataset artifact stage and the `dataset`
subcommand are `benchmark.artifacts.datasets` and `benchmark.artifacts.cli`; the tests' synthetic
dataset is `tests/synthetic_datasets.py`."""
