"""The HTML report renders in headless Chromium with every figure loaded (screenshot checked)."""

from __future__ import annotations

import base64
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from benchmark.report import ReportOptions, generate_report
from tests.synthetic_results import (
    SyntheticSuite,
    default_tasks,
    level_curve,
    synthetic_lookup,
    write_synthetic_results,
)

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="/usr/bin/chromium is absent (apt-get install chromium)"
)


def _chromium(tmp_path: Path, name: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(CHROMIUM), *FLAGS, f"--user-data-dir={tmp_path / ('profile-' + name)}", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tasks = default_tasks(3)
    levels = {"sac": 0.6, "ppo": 0.4, "sac:small": 0.5, "sac:lr[tau=0.001]": 0.3}
    levels["sac:lr[tau=0.01]"] = 0.55
    suite = SyntheticSuite(
        "browser",
        tasks,
        ["sac", "ppo"],
        range(3),
        level_curve(levels),
        variants=[
            {"name": "small", "algorithms": ["sac"], "overrides": {"batch_size": 64}},
            {"name": "lr", "algorithms": ["sac"], "grid": {"tau": [0.001, 0.01]}},
        ],
        statuses={("ppo", tasks[0].name, 2): "failed"},
    )
    results = write_synthetic_results(tmp_path_factory.mktemp("results") / "browser", suite)
    options = ReportOptions(
        lookup=synthetic_lookup(tasks), reps=200, profile_reps=100, task_reps=200, curve_reps=100
    )
    return generate_report(results, tmp_path_factory.mktemp("out") / "browser", options).index


def test_every_image_is_an_embedded_png(page: Path) -> None:
    html = page.read_text()
    sources = re.findall(r'<img src="([^"]+)"', html)
    assert len(sources) == 7  # curves, returns, aggregates, profiles, P(X>Y), ablation, sweep
    for src in sources:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]).startswith(PNG_MAGIC)
    assert "http://" not in html and "https://" not in html  # nothing to fetch: opens from disk


def test_page_renders_with_every_figure_loaded(page: Path, tmp_path: Path) -> None:
    dom = _chromium(tmp_path, "dom", "--virtual-time-budget=10000", "--dump-dom", page.as_uri())
    assert dom.returncode == 0, dom.stderr[-2000:]
    body = re.search(r"<body[^>]*>", dom.stdout)
    assert body, dom.stdout[:500]
    marks = dict(re.findall(r'data-images-(\w+)="(\d+)"', body.group(0)))
    assert marks == {"total": "7", "loaded": "7", "failed": "0"}, body.group(0)
    assert dom.stdout.count('data-loaded="yes"') == 7

    shot = tmp_path / "screenshot.png"
    run = _chromium(
        tmp_path, "shot", f"--screenshot={shot}", "--window-size=1280,3000", page.as_uri()
    )
    assert run.returncode == 0 and shot.is_file(), run.stderr[-2000:]
    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.shape == (3000, 1280)
    assert pixels.std() > 20  # not blank: text, tables and figures
    # the figures are drawn: a good share of the page is neither white nor near-white
    assert (pixels < 200).mean() > 0.02
