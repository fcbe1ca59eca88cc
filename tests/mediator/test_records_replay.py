"""Refactors may not change what was measured: evaluate replays episodes of the shipped records."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from when2ask_manip.cli import main

RECORDS = Path(__file__).resolve().parents[2] / "docs" / "records"
# What an episode's outcome is (not its wall times, which the machine decides).
OUTCOME = ("seed", "spec_index", "stage1", "stage2", "stage3", "success", "interactions",
           "steps", "end", "options")


def _outcome(record: dict) -> dict:
    return {k: record[k] for k in OUTCOME if k in record}


def _recorded(path: Path) -> list[dict]:
    raw = gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_bytes()
    return json.loads(raw)["episodes"]


@pytest.mark.parametrize("record, flags", [
    ("headroom/network_hardcoded.json.gz", ["--method", "hardcoded"]),
    ("table2/network/cells/network_when2ask-pen0.03-t0_s0_e0-249.json.gz",
     ["--method", "when2ask", "--deterministic"]),
])
def test_a_pickplace_episode_replays_its_record(tmp_path, record, flags):
    """Test episode 1 (reset seed 1, spec 1) of the headroom record, in the network regime
    with the learned skills; the When2Ask record is Table 2's seed-0 cell, whose policy is the
    shipped network one."""
    out = tmp_path / "r.json"
    assert main(["evaluate", "--actor", "learned", "--skill-rules", "network", *flags,
                 "--episodes", "1", "--seed", "1", "--num-envs", "1", "--workers", "0",
                 "--json", str(out)]) == 0
    (ran,) = json.loads(out.read_text())["episodes"]
    assert _outcome(ran) == _outcome(_recorded(RECORDS / record)[1])


def test_a_minigrid_room_replays_its_record(tmp_path):
    out = tmp_path / "r.json"
    assert main(["evaluate", "--task", "minigrid-key-in-box", "--method", "onchange",
                 "--episodes", "5", "--seed", "0", "--json", str(out)]) == 0
    ran = json.loads(out.read_text())["episodes"]
    recorded = _recorded(RECORDS / "minigrid_onchange" / "key-in-box_onchange.json")[:5]
    assert [_outcome(r) for r in ran] == [_outcome(r) for r in recorded]
