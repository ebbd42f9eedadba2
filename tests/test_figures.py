"""The committed gallery (make figures): every figure it shows is committed, every committed
figure is shown, and each is the one jetgen/figures.py draws."""

import re
from pathlib import Path

from jetgen import figures
from jetgen.campaigns import CAMPAIGNS

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_the_gallery_shows_exactly_the_committed_figures_each_under_its_thesis_figure():
    text = (DOCS / "README.md").read_text()
    shown = re.findall(r"!\[[^\]]*\]\(figures/([^)]+)\)", text)
    committed = sorted(p.name for p in (DOCS / "figures").glob("*.png"))
    assert sorted(shown) == committed
    drawn = [name for name, _, _ in figures.DEMO + figures.MORE]
    drawn += [f"{n}.png" for n, _ in figures.SWEPT]
    assert sorted(drawn) == committed
    for name, figure, _ in figures.DEMO + figures.MORE:
        assert f"## {figure}: " in text and (DOCS / "figures" / name).stat().st_size > 10_000
    assert "## Not drawn" in text
    assert sorted(n for n, _ in figures.SWEPT) == sorted(CAMPAIGNS)  # every campaign is shown
