"""The reproduction report runs end to end (at tiny counts) and computes its verdicts."""

from __future__ import annotations

from fleet.cli import main
from studies.montecarlo import Cell, RunRecord
from studies.reproduction import BEGIN_5, END_5, _beats, _combine, _magnitude, merge_chapter5


def test_reproduce_writes_every_table_at_tiny_counts(tmp_path, capsys):
    out = tmp_path / "reproduction.md"
    assert main(["reproduce", "--runs", "1", "--population", "8", "--iterations", "2",
                 "--samples", "60", "--classes", "1", "--jobs", "1", "--out", str(out)]) == 0
    text = out.read_text()
    for heading in ("## Table 2.4", "### Without obstacles", "### With obstacles", "## Table 3.2",
                    "### 2D", "### 3D", "## Table 3.3", "## How this was made", "## Chapter 5",
                    "### Table 5.4", "### Section 5.7.3"):
        assert heading in text
    assert text.index("## Table 3.3") < text.index(BEGIN_5) < text.index("## How this was made")
    assert text.count("- QPSO beats PSO:") == 2
    assert "SSD finds better paths than CC/CS" in text
    assert "SSD wins most often" in text
    assert "| qpso-fs | 7,500.0 ± 11.9 |" in text          # the thesis's numbers beside ours


def rec(label: str, run: int, fitness: float) -> RunRecord:
    algorithm, _, decomposition = label.partition("-")
    return RunRecord(Cell(algorithm, decomposition or None), run, True, fitness, fitness, 1, 0.0,
                     ())


def test_verdicts_follow_the_numbers():
    better = [rec("qpso-fs", r, 100.0 + r) for r in range(12)]
    worse = [rec("pso-fs", r, 110.0 + r) for r in range(12)]
    verdict, evidence = _beats(better + worse, "qpso-fs", "pso-fs")
    assert verdict is True and "p = " in evidence
    verdict, _ = _beats(better + worse, "pso-fs", "qpso-fs")
    assert verdict is False
    same = [rec("ga-fs", r, 100.0 + r) for r in range(12)]
    verdict, evidence = _beats(better + same, "qpso-fs", "ga-fs")
    assert verdict is None and "no significant difference" in evidence


def test_chapter5_section_alone_replaces_itself_and_keeps_the_rest(tmp_path, capsys):
    out = tmp_path / "reproduction.md"
    out.write_text("# Reproduction of the thesis comparisons (chapters 2-3)\n\nintro\n\n"
                   "## Table 2.4: kept\n\nrows\n\n## How this was made\n\n- kept too\n")
    args = ["reproduce", "--only", "chapter5", "--runs", "1", "--population", "6",
            "--iterations", "2", "--samples", "40", "--jobs", "1", "--out", str(out)]
    assert main(args) == 0
    first = out.read_text()
    assert first.startswith("# Reproduction of the thesis comparisons (chapters 2, 3 and 5)")
    assert "## Table 2.4: kept\n\nrows" in first and first.endswith("- kept too\n")
    assert first.index(BEGIN_5) < first.index(END_5) < first.index("## How this was made")
    for heading in ("### Table 5.4", "### Table 5.5", "### Table 5.6", "### Table 5.7",
                    "### Section 5.7.4", "### Section 5.7.1", "### Section 5.7.2",
                    "### Section 5.7.3", "### Chapter 5 verdicts at a glance"):
        assert heading in first
    # The thesis's figures stand beside ours.
    assert "| Centroid | 85,144 | 11,928 | 14.01 % |" in first
    assert ("| Optimised mass-centre | deterministic | 62,332 | 1,784 | 1,189,017 | 14,224 |"
            in first)
    assert main(args) == 0                       # a second run replaces the section
    second = out.read_text()
    assert second.count(BEGIN_5) == 1 and second.count(END_5) == 1
    assert "## Table 2.4: kept" in second


def test_merge_chapter5_without_a_report_or_markers():
    section = [BEGIN_5, "## Chapter 5: x", "", END_5]
    alone = merge_chapter5(None, section)
    assert alone.startswith("# Reproduction") and "## Chapter 5: x" in alone
    appended = merge_chapter5("# Reproduction of the thesis comparisons (chapters 2-3)\n\nold\n",
                              section)
    assert appended.index("old") < appended.index(BEGIN_5)
    assert merge_chapter5(appended, [BEGIN_5, "new", END_5]).count("## Chapter 5: x") == 0


def test_a_claimed_size_of_effect_is_judged_within_ten_points():
    assert "**confirmed**" in _magnitude(50.0, 55.0, "Energy E")
    assert "**refuted**" in _magnitude(4.0, 55.0, "Energy E")
    assert "**not shown**" in _magnitude(None, 55.0, "Energy E")
    verdict, _ = _combine([(True, "a"), (None, "b")], ["x", "y"])
    assert verdict is None
    assert _combine([(True, "a"), (False, "b")], ["x", "y"])[0] is False
    assert _combine([(True, "a"), (True, "b")], ["x", "y"])[0] is True
