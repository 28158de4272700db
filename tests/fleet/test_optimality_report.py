"""docs/planner.md's optimality tables (benchmarks/optimality_report.py): rendered from the
keys of ``fleet bench optimality --json``, parts merged with the bench's own distributions,
the block rewritten between its markers only; ``--part`` parsing."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.optimality_report import BEGIN, END, NAME, merge, optimality_markdown, \
    replace_block
from benchmarks.planning import optimality_parts
from fleet.errors import FleetInputError

DOC = Path(__file__).resolve().parents[2] / "docs" / "planner.md"


def side(gaps_q, gaps_p, field):
    return {"field": field, "reference": {"time_s": 30000.0},
            "qpso": {"gap_pct": gaps_q, "cpu_seconds": [1.0, 3.0]},
            "qpso_polish": {"gap_pct": gaps_p, "cpu_seconds": [0.5, 1.5]}}


def test_merged_parts_give_the_distribution_of_all_their_rows():
    a = {"benchmark": "optimality", "redrawn": [side([0.5, 0.1], [0.01, 0.0], 100)],
         "redrawn_qpso_vs_reference": {"median_pct": 0.3}}
    b = {"benchmark": "optimality", "redrawn": [side([0.9, 0.2], [0.02, 0.03], 101)]}
    merged = merge([a, b])
    assert [r["field"] for r in merged["redrawn"]] == [100, 101]
    q = merged["redrawn_qpso_vs_reference"]
    assert q["median_pct"] == pytest.approx(0.35) and q["worst_pct"] == 0.9 and q["runs"] == 4
    assert merged["redrawn_qpso_polish_vs_reference"]["worst_pct"] == 0.03
    assert merged["redrawn_qpso_cpu_seconds_total"] == 8.0
    text = optimality_markdown(merged)
    assert "| 101 | 30,000.0 | +0.550 % / +0.900 % | +0.025 % / +0.030 % | 2.0 / 1.0 |" in text
    assert "| 2 re-drawn fields (100-101): qpso | +0.350 % | +0.900 % |" in text
    with pytest.raises(ValueError, match="both have 'table_3_2'"):
        merge([{"table_3_2": {}}, {"table_3_2": {}}])


def test_the_block_is_rewritten_between_its_markers_only():
    begin, end = BEGIN.format(name=NAME), END.format(name=NAME)
    text = f"# T\nkept\n{begin}\nold\n{end}\nkept too\n"
    assert replace_block(text, "new\n") == f"# T\nkept\n{begin}\nnew\n{end}\nkept too\n"
    with pytest.raises(ValueError, match="no block"):
        replace_block("# T\n", "x")
    doc = DOC.read_text()
    assert doc.count(begin) == 1 and doc.count(end) == 1 and doc.index(begin) < doc.index(end)


def test_parts():
    kw = optimality_parts(["redrawn:100-102", "scenarios:single-auv", "table-3.2"])
    assert kw["redrawn"] == (100, 101, 102) and kw["scenario_names"] == ("single-auv",)
    assert kw["table_3_2"] and not kw["closed_form"] and kw["fields"] == 0
    assert optimality_parts(["redrawn"])["redrawn"] == tuple(range(100, 120))
    for bad in ("fields:3", "everything", "redrawn:x-y"):
        with pytest.raises(FleetInputError, match="--part"):
            optimality_parts([bad])


def test_a_part_naming_a_scenario_that_is_not_a_2d_file_of_scenarios_is_refused():
    # It crashed the bench with a traceback (an empty table); now exit 2 with the name.
    for bad, name in (("scenarios:nope", "nope"), ("scenarios:single-auv,nope", "nope"),
                      ("scenarios:norkyst-rendezvous", "norkyst-rendezvous")):   # 3D
        with pytest.raises(FleetInputError, match=f"'{name}' is not a 2D scenario"):
            optimality_parts([bad])
