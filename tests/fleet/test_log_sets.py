"""``fleet analyze``, ``fleet replay`` and ``fleet log recover`` on a split log set, and the split
settings of ``fleet recorder`` and ``[run]`` (issue 13, item 5)."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from benchmarks.logs import write_day_log
from fleet.analysis import analyze, load_run
from fleet.cli import main
from fleet.scenario.reader import load_scenario
from ground.replay import Replayer
from protocols.mcap_log import (LogWriter, companion, log_files, read_log, read_metadata,
                                read_summary)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """An hour of the default fleet's traffic (6 s of log time) as one file and as a set split
    every second."""
    root = tmp_path_factory.mktemp("logs")
    whole = root / "whole" / "run.mcap"
    whole.parent.mkdir()
    write_day_log(whole, hours=1.0)
    split = root / "split" / "run.mcap"
    split.parent.mkdir()
    w = LogWriter(split, split_seconds=1.0)
    w.metadata("run", read_metadata(whole)["run"])
    for k, m in enumerate(read_log(whole)):
        w.write(m.key, m.payload, m.log_time_ns)
        if k % 100 == 99:                      # the recorder closes a chunk every 0.25 s
            w.flush()
    w.finish()
    return whole, split


def _figures(figures: dict) -> dict:
    return {k: v for k, v in figures.items() if k != "log"}


def test_a_split_set_analyses_as_the_same_run_in_one_file(logs):
    whole, split = logs
    files = log_files(split)
    assert len(files) == 6
    one, many = analyze(load_run(whole)), analyze(load_run(split))
    assert _figures(many) == _figures(one)
    # 1,080 telemetry samples of nine MAVLink frames each (GPS_RAW_INT the ninth)
    assert many["messages"] == one["messages"] == 12_846 and one["all_met"]
    assert one["vehicles"]["auv1"]["arrival_s"] is not None


def test_fleet_analyze_takes_a_run_directory_or_the_first_file_and_two_are_two_runs(logs, capsys):
    whole, split = logs
    assert main(["analyze", str(split.parent), "--json"]) == 0
    by_dir = json.loads(capsys.readouterr().out)
    assert main(["analyze", str(split), "--json"]) == 0
    by_first = json.loads(capsys.readouterr().out)
    assert _figures(by_dir) == _figures(by_first) == _figures(analyze(load_run(whole)))
    assert main(["analyze", str(split.parent), str(whole), "--json"]) == 0
    both = json.loads(capsys.readouterr().out)
    assert set(both) == {"a", "b"} and _figures(both["a"]) == _figures(both["b"])


def test_a_run_directory_means_the_log_its_summary_names(logs, tmp_path, capsys):
    whole, _ = logs
    (tmp_path / "run.mcap").write_bytes(whole.read_bytes()[:100_000])    # a killed recorder's
    (tmp_path / "run-recovered.mcap").write_bytes(whole.read_bytes())
    (tmp_path / "summary.json").write_text(json.dumps({"log": "run-recovered.mcap"}))
    assert main(["analyze", str(tmp_path), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert Path(figures["log"]).name == "run-recovered.mcap" and figures["all_met"]


def test_a_set_with_a_file_missing_is_refused_naming_it(logs, tmp_path, capsys):
    _, split = logs
    for f in log_files(split):
        if f.name != "run-0003.mcap":
            (tmp_path / f.name).write_bytes(f.read_bytes())
    assert main(["analyze", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "run-0003.mcap is missing from its split set" in err[0]
    assert main(["replay", str(tmp_path / "run.mcap")]) == 2


class _Bus:
    def __init__(self) -> None:
        self.published: list[tuple[str, bytes]] = []
        self.tokens: list[str] = []

    def watch_tokens(self, key, callback):
        return self

    def declare_token(self, key):
        self.tokens.append(key)
        return self

    def publish(self, key, payload):
        self.published.append((key, payload))

    def close(self) -> None:
        pass


def test_replay_plays_a_split_set_in_time_order_as_the_one_file(logs):
    whole, split = logs
    expected = [(m.key, m.payload) for m in read_log(whole) if not m.key.startswith("foxglove/")]
    bus = _Bus()
    result = asyncio.run(Replayer(bus, log_files(split), speed=1e6, settle=0.0).run(
        asyncio.Event()))
    assert bus.published == expected
    assert result["messages"] == result["of"] == len(expected) and result["files"] == 6
    assert result["vehicles"] == ["asv1", "auv1", "auv2"]
    assert sorted(bus.tokens) == ["fleet/alive/asv1", "fleet/alive/auv1", "fleet/alive/auv2"]


def test_fleet_log_recover_on_a_run_directory_writes_the_recovered_set(logs, tmp_path, capsys):
    _, split = logs
    run = tmp_path / "run"
    run.mkdir()
    files = log_files(split)
    for f in files:
        (run / f.name).write_bytes(f.read_bytes())
    last = run / files[-1].name
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])    # killed mid-chunk
    out = tmp_path / "fixed" / "run-recovered.mcap"
    out.parent.mkdir()
    assert main(["log", "recover", str(run), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "run-0005.mcap: damaged" in text and "run-0004.mcap: whole" in text
    assert "(+ 5 more files: run-recovered-0001.mcap ...)" in text
    recovered = log_files(out)
    assert [f.name for f in recovered] == ["run-recovered.mcap"] + [
        companion(out, k).name for k in range(1, 6)]
    whole_counts = [sum(read_summary(f).counts.values()) for f in files[:-1]]
    assert [sum(read_summary(f).counts.values()) for f in recovered[:-1]] == whole_counts
    assert 0 < sum(read_summary(recovered[-1]).counts.values()) < \
        sum(read_summary(files[-1]).counts.values())
    assert main(["log", "recover", str(run), "--out", str(run / "run-0002.mcap")]) == 2


def test_recorder_split_flags_below_their_floor_exit_2(capsys):
    for flags in (["--split-bytes", "1000"], ["--split-bytes", "lots"], ["--split-bytes", "inf"],
                  ["--split-seconds", "0.5"], ["--split-seconds", "-1"]):
        with pytest.raises(SystemExit) as info:
            main(["recorder", "--out", "x.mcap", *flags])
        assert info.value.code == 2
        assert f"argument {flags[0]}" in capsys.readouterr().err


@pytest.mark.parametrize(("key", "value", "expected"), [
    ("log_split_bytes", "1000", "0 (never split) or an integer number of bytes >= 65536"),
    ("log_split_bytes", "1.5e9", "an integer"),
    ("log_split_seconds", "0.5", "0 (never split) or seconds >= 1"),
    ("log_split_seconds", "-60", ">= 0"),
])
def test_bad_split_keys_in_run_exit_2_with_the_key_path(tmp_path, capsys, key, value, expected):
    text = (ROOT / "scenarios" / "default.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(text.replace("[run]\n", f"[run]\n{key} = {value}\n", 1))
    assert main(["recorder", str(path), "--out", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert f"run.{key}" in err and expected in err, err


def test_split_keys_in_run_are_read(tmp_path):
    text = (ROOT / "scenarios" / "default.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(text.replace("[run]\n", "[run]\nlog_split_bytes = 268435456\n"
                                 "log_split_seconds = 0\n", 1))
    run = load_scenario(path).run
    assert (run.log_split_bytes, run.log_split_seconds) == (268435456, 0.0)
    default = load_scenario(ROOT / "scenarios" / "default.toml").run
    assert (default.log_split_bytes, default.log_split_seconds) == (None, None)
