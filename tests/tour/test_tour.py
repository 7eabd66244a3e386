"""bellkit tour: every section runs (quick budgets) and the report is complete and self-contained."""

import re

import pytest

from bellkit.tour import run_tour


@pytest.fixture(scope="module")
def quick_tour(tmp_path_factory):
    return run_tour(tmp_path_factory.mktemp("tour"), quick=True, progress=False)


def test_every_section_runs_and_reports(quick_tour):
    assert [s.number for s in quick_tour.sections] == [1, 2, 3, 4, 5, 6, 7]
    assert all(s.summary for s in quick_tour.sections)
    robot = quick_tour.sections[2]
    # the one printed digit of the notes that is off is found by computing, and named
    assert "printed 470.72, computed 470.7259" in robot.summary
    assert "printed digits off: 1" in robot.summary


def test_html_report_is_self_contained_with_every_figure(quick_tour):
    page = quick_tour.html.read_text()
    assert page.startswith("<!DOCTYPE html>")
    # nothing loaded from outside (a script, image or style); the one link is to the local explorer
    assert not re.search(r"""src=["']https?://|<link[^>]*href=["']https?://|@import""", page)
    assert re.findall(r"""<a [^>]*href=["']([^"']+)""", page) == ["http://127.0.0.1:8765/"]
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    figures = sorted(p.name for p in (quick_tour.markdown.parent / "figures").glob("*.png"))
    assert len(images) == len(figures) >= 6
    assert all(len(b) > 2000 for b in images)
    for n in range(1, 7):
        assert f'id="section-{n}"' in page


def test_markdown_report_has_the_tables(quick_tour):
    md = quick_tour.markdown.read_text()
    assert "| policy | average reward |" in md
    assert "470.72" in md and "pi*" in md
    assert md.count("![") == len(list((quick_tour.markdown.parent / "figures").glob("*.png")))


def test_one_section_from_the_command_line(cli, tmp_path):
    code, out, err = cli("tour", "--section", "3", "--out", str(tmp_path), "--no-progress")
    assert code == 0, err
    assert "3. The robot on a line" in out and (tmp_path / "report.html").exists()
    code, _, err = cli("tour", "--section", "9", "--out", str(tmp_path), "--no-progress")
    assert code == 2 and "section 9 does not exist" in err


def test_dqn_section_without_the_deep_extra_says_how_and_goes_on(monkeypatch):
    import sys

    from bellkit.tour.sections import dqn

    monkeypatch.setitem(sys.modules, "bellkit.deep", None)  # as if JAX were not installed
    sec = dqn(True, lambda step: None)
    assert "pip install 'bellkit[deep]'" in sec.summary
    assert any("pip install 'bellkit[deep]'" in b for b in sec.blocks if isinstance(b, str))
