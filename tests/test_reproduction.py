"""The paper-beside-run tables and HTML that the reproduction notebook shows."""

import base64
import dataclasses
import html
import re
from pathlib import Path

import matplotlib.pyplot as plt
import pytest

from recovery_drake.report import reproduction
from recovery_drake.report.figures import figure4_positions

# The paper's captions of Fig. 4 and Fig. 5 and the paragraph after each,
# verbatim, with the citation (section 4.1) in its header.
PAPER_QUOTES = Path(__file__).resolve().parent / "data" / "paper_quotes.txt"


def _paper_passages() -> str:
    """The shipped passages without their '#' header, whitespace collapsed."""
    lines = PAPER_QUOTES.read_text(encoding="utf-8").splitlines()
    return " ".join(" ".join(line for line in lines if not line.startswith("#")).split())


def test_shipped_scenario_holds_every_section_4_1_number(paper_scenario):
    rows = reproduction.parameter_rows(paper_scenario)
    assert len(rows) == len(reproduction.PAPER_PARAMETERS)
    assert [row[-1] for row in rows] == ["yes"] * len(rows)
    masses = dict((row[0], row[3]) for row in rows)[reproduction.PAPER_PARAMETERS[-1][0]]
    assert masses == "[3.81704, 3.375, 3.375]"


def test_a_changed_parameter_is_flagged(paper_scenario):
    heavier = dataclasses.replace(
        paper_scenario, quadrotor=dataclasses.replace(paper_scenario.quadrotor, mass_kg=2.0)
    )
    flagged = [row[0] for row in reproduction.parameter_rows(heavier) if row[-1] == "no"]
    assert flagged == ["quadrotor mass m"]


def test_timeline_of_the_paper_run(paper_run):
    rows = {
        event.split(" (")[0]: (paper, ours)
        for event, paper, ours in reproduction.timeline_rows(paper_run)
    }
    assert rows["quadrotor enters the arm's scope"] == ("about 3rd second", "3.25 s")
    assert rows["tip reaches the centre of mass"][0] == "about 10th second"
    # The joints start when the planner engages, just after the scope entry.
    start = float(rows["arm joints start to move"][1].split()[0])
    assert 3.25 <= start < 3.5
    assert rows["capture"][1] == "4.86 s"
    assert rows["tip error at the end"][1].endswith("mm at 15 s")


def test_timeline_of_a_short_run_says_what_did_not_happen(paper_scenario):
    from recovery_drake.systems.simulation import run_scenario

    rows = reproduction.timeline_rows(run_scenario(paper_scenario, duration_s=1.0))
    ours = dict((event.split(" (")[0], value) for event, _, value in rows)
    assert ours["quadrotor enters the arm's scope"] == "not within the run"
    assert ours["capture"] == "not within the run"


def test_markdown_table_shape():
    table = reproduction.markdown_table(("a", "b"), [("1", "x|y")])
    assert table.splitlines() == ["| a | b |", "| --- | --- |", "| 1 | x\\|y |"]


def test_figure_beside_the_paper(paper_run):
    figure = figure4_positions(paper_run)
    page = reproduction.figure_beside_paper_html(figure, reproduction.PAPER_FIGURE_4_TEXT, "Fig. 4")
    plt.close(figure)
    (image,) = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert base64.b64decode(image)[:8] == b"\x89PNG\r\n\x1a\n"
    assert html.escape("manipulator's scope at about 3rd second") in page


def test_animation_iframe_escapes_the_page():
    page = '<html><body><script>var s = "a & b";</script></body></html>'
    embedded = reproduction.animation_iframe_html(page, height_px=300)
    (srcdoc,) = re.findall(r'srcdoc="([^"]*)"', embedded)
    assert html.unescape(srcdoc) == page
    assert "height:300px" in embedded
    assert not embedded.startswith("<iframe")


@pytest.mark.parametrize(
    "text",
    [reproduction.PAPER_FIGURE_4_TEXT, reproduction.PAPER_FIGURE_5_TEXT],
    ids=["figure_4", "figure_5"],
)
def test_paper_quotes_are_verbatim(text):
    """Each quoted sentence is in the paper's passages shipped in tests/data/."""
    passages = _paper_passages()
    for sentence in text.split("[...]"):
        assert " ".join(sentence.split()) in passages, sentence


def test_shipped_passages_cite_the_paper():
    header = " ".join(
        line.lstrip("# ") for line in PAPER_QUOTES.read_text().splitlines() if line.startswith("#")
    )
    for name in ("Jiang", "Liu", "Yuan", "Wang", "Liang", "A New Concept of UAV Recovering System"):
        assert name in header and name in reproduction.PAPER_CITATION
    assert "section 4" in header and "2019" in header
