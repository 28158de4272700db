"""The reproduction report runs end to end (at tiny counts) and computes its verdicts."""

from __future__ import annotations

from fleet.cli import main
from fleet.montecarlo import Cell, RunRecord
from fleet.reproduction import _beats


def test_reproduce_writes_every_table_at_tiny_counts(tmp_path, capsys):
    out = tmp_path / "reproduction.md"
    assert main(["reproduce", "--runs", "1", "--population", "8", "--iterations", "2",
                 "--samples", "60", "--classes", "1", "--jobs", "1", "--out", str(out)]) == 0
    text = out.read_text()
    for heading in ("## Table 2.4", "### Without obstacles", "### With obstacles", "## Table 3.2",
                    "### 2D", "### 3D", "## Table 3.3", "## How this was made"):
        assert heading in text
    assert text.count("- QPSO beats PSO:") == 2
    assert "SSD finds better paths than CC/CS" in text
    assert "SSD wins most often" in text
    assert "| qpso-fs | 7,500.0 ± 11.9 |" in text          # the thesis's numbers beside ours


def rec(label: str, run: int, fitness: float) -> RunRecord:
    algorithm, _, decomposition = label.partition("-")
    return RunRecord(Cell(algorithm, decomposition or None), run, True, fitness, fitness, 1, 0.0, ())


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
