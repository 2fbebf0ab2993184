"""`scripts/dataset_outliers.py`: the episode whose observations leave the others' range is
ranked first, with its feature and how far above the rest it is."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmark.datasets.format import EPISODE_BOUNDS, OBSERVATIONS
from tests.helpers import load_script
from tests.synthetic_datasets import write_synthetic_dataset


def test_a_diverged_episode_is_ranked_first_with_its_feature(tmp_path: Path) -> None:
    script = load_script("dataset_outliers")
    write_synthetic_dataset(tmp_path, episodes=30)
    observations = np.load(tmp_path / OBSERVATIONS)
    start, end = np.load(tmp_path / EPISODE_BOUNDS)[7]
    observations[start + 3 : end, 2] = 677.0  # episode 7's third feature runs away
    np.save(tmp_path / OBSERVATIONS, observations)

    report = script.outlier_report(tmp_path, top=2, limit=10.0)
    first = report["top_episodes"][0]
    assert (first["episode"], first["feature"], first["max_abs"]) == (7, 2, 677.0)
    assert first["ratio"] > 100
    assert report["steps_beyond_limit"]["count"] == end - start - 3
    assert report["max_abs_by_feature"][0] == {"feature": 2, "value": 677.0}
    assert report["top_episodes"][1]["max_abs"] < 10
