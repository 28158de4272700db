"""The ``[comms]`` scenario table (fleet.scenario.comms, scenarios/README.md): defaults, old
scenarios unchanged, and bad values refused with exit 2 naming the key path."""

from __future__ import annotations

import copy

import pytest

from fleet.cli import main
from fleet.errors import ScenarioError
from fleet.scenario.reader import load_scenario, parse_scenario
from sim_ocean.model.comms_channel import ChannelParams, CommsModel

BASE = {"name": "t", "ocean": {"size": [5000.0, 5000.0], "uniform": [0.1, 0.0]},
        "vehicles": [{"id": "asv", "kind": "asv", "start": [100.0, 100.0], "speed": 2.0},
                     {"id": "auv1", "start": [300.0, 100.0], "speed": 2.0},
                     {"id": "auv2", "start": [100.0, 300.0], "speed": 2.0}],
        "rendezvous": {"scheme": "centroid"},
        "planner": {"population": 4, "iterations": 1, "samples": 50}}


def _with(**comms):
    data = copy.deepcopy(BASE)
    data["comms"] = comms
    return data


def test_no_comms_table_is_the_ideal_model_as_before():
    s = parse_scenario(copy.deepcopy(BASE))
    assert s.comms == ChannelParams() and s.comms.model is CommsModel.IDEAL


def test_the_keys_read_into_the_channel_parameters():
    s = parse_scenario(_with(model="acoustic", acoustic_range_m=1000, acoustic_bitrate_bps=80,
                             acoustic_frame_bytes=32, acoustic_loss=0.1, sound_speed_mps=1480,
                             tdma_cycle_s=30, radio_range_m=5000, radio_bitrate_bps=9600,
                             iridium=True, iridium_latency_s=300))
    c = s.comms
    assert (c.model, c.acoustic_range_m, c.acoustic_bitrate_bps, c.acoustic_frame_bytes) == (
        CommsModel.ACOUSTIC, 1000.0, 80.0, 32)
    assert (c.acoustic_loss, c.sound_speed_mps, c.tdma_cycle_s) == (0.1, 1480.0, 30.0)
    assert (c.radio_range_m, c.radio_bitrate_bps, c.iridium, c.iridium_latency_s) == (
        5000.0, 9600.0, True, 300.0)
    d = parse_scenario(_with(model="acoustic")).comms
    assert (d.acoustic_range_m, d.acoustic_bitrate_bps, d.acoustic_frame_bytes,
            d.acoustic_loss, d.sound_speed_mps, d.tdma_cycle_s) == (3000.0, 5000.0, 256, 0.05,
                                                                     1500.0, 20.0)


@pytest.mark.parametrize(("comms", "key", "expected"), [
    ({"model": "optical"}, "comms.model", "one of 'ideal', 'acoustic'"),
    ({"acoustic_bitrate_bps": 0}, "comms.acoustic_bitrate_bps", "a number > 0.0"),
    ({"acoustic_bitrate_bps": -80}, "comms.acoustic_bitrate_bps", "a number > 0.0"),
    ({"acoustic_range_m": 0.0}, "comms.acoustic_range_m", "a number > 0.0"),
    ({"radio_range_m": -1.0}, "comms.radio_range_m", "a number > 0.0"),
    ({"radio_bitrate_bps": 0}, "comms.radio_bitrate_bps", "a number > 0.0"),
    ({"sound_speed_mps": 0}, "comms.sound_speed_mps", "a number > 0.0"),
    ({"acoustic_frame_bytes": 20}, "comms.acoustic_frame_bytes", "at least 21 bytes"),
    ({"acoustic_loss": 1.0}, "comms.acoustic_loss", "in [0, 1)"),
    ({"acoustic_loss": -0.1}, "comms.acoustic_loss", "a number >= 0.0"),
    ({"tdma_cycle_s": 0}, "comms.tdma_cycle_s", "a number > 0.0"),
    # 3 vehicles x (2 s guard + 21 B at 80 bps = 2.1 s) = 12.3 s at least
    ({"model": "acoustic", "acoustic_bitrate_bps": 80, "tdma_cycle_s": 12},
     "comms.tdma_cycle_s", "at least 12.3 s for 3 vehicles"),
    ({"acoustic_bitrate": 80}, "comms.acoustic_bitrate", "acoustic_bitrate_bps"),
])
def test_bad_values_name_the_key(comms, key, expected):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_with(**comms))
    text = str(info.value)
    assert key in text and expected in text, text


def test_a_short_cycle_is_fine_for_the_ideal_model():
    c = parse_scenario(_with(acoustic_bitrate_bps=80, tdma_cycle_s=12)).comms
    assert c.model is CommsModel.IDEAL and c.tdma_cycle_s == 12.0


def test_fleet_plan_exits_2_naming_the_key(tmp_path, capsys):
    text = """name = "t"
[ocean]
size = [5000.0, 5000.0]
uniform = [0.1, 0.0]
[[vehicles]]
id = "auv1"
start = [100.0, 100.0]
speed = 2.0
[rendezvous]
scheme = "fixed"
point = [900.0, 900.0]
[comms]
model = "acoustic"
acoustic_frame_bytes = 16
"""
    path = tmp_path / "bad-comms.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError):
        load_scenario(path)
    assert main(["plan", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1
    assert "comms.acoustic_frame_bytes = 16" in err and "at least 21 bytes" in err
