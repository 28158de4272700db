"""The docs' generated blocks (benchmarks/runtime_report.py, `make docs-figures`): the generator
rewrites only between its markers, refuses a document without them, and every block it makes
has its place in docs/runtime.md, docs/reliability.md or docs/logs.md."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.runtime_report import BEGIN, BLOCKS, END, _command, replace_block

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_a_block_is_rewritten_between_its_markers_and_nothing_else_changes():
    text = (f"# T\nprose 1\n{BEGIN.format(name='a')}\nold 12.5 s\n{END.format(name='a')}\n"
            f"prose 2\n{BEGIN.format(name='b')}\nkept\n{END.format(name='b')}\n")
    new = replace_block(text, "a", "new 13.0 s\nsecond line\n")
    assert new == (f"# T\nprose 1\n{BEGIN.format(name='a')}\nnew 13.0 s\nsecond line\n"
                   f"{END.format(name='a')}\nprose 2\n{BEGIN.format(name='b')}\nkept\n"
                   f"{END.format(name='b')}\n")
    assert replace_block(new, "a", "new 13.0 s\nsecond line") == new      # idempotent


def test_a_document_without_the_markers_is_refused():
    with pytest.raises(ValueError, match="no block 'a'"):
        replace_block("# T\nno markers\n", "a", "x")


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_every_block_has_its_markers_once_in_its_document(name):
    doc, _ = BLOCKS[name]
    text = (DOCS / doc).read_text()
    assert text.count(BEGIN.format(name=name)) == 1 and text.count(END.format(name=name)) == 1
    assert text.index(BEGIN.format(name=name)) < text.index(END.format(name=name))


def test_the_commands_are_printed_as_a_user_types_them():
    root = Path(__file__).resolve().parents[2]
    argv = ["python", "-m", "fleet", "run", str(root / "tests/data/mini-fleet.toml"), "--out",
            "/tmp/x", "--json", "--fault", "kill:coordinator@30%", "--standby-coordinator"]
    assert _command(argv) == ("fleet run tests/data/mini-fleet.toml --fault kill:coordinator@30% "
                              "--standby-coordinator")
