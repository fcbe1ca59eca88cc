"""The response cache: keys, hits, and a file shared by two processes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from when2ask_manip.planner.cache import ResponseCache, cache_key


def test_keys_separate_backend_model_and_prompt():
    keys = {cache_key("transformers", "m", "p"), cache_key("http", "m", "p"),
            cache_key("transformers", "n", "p"), cache_key("transformers", "m", "q")}
    assert len(keys) == 4


def test_two_processes_share_a_cache_file(tmp_path):
    path = tmp_path / "cache.json"
    child = (
        "import sys; from when2ask_manip.planner.cache import ResponseCache;"
        "c = ResponseCache(sys.argv[1]); c.put('a', {'option': 'Pick(apple)'});"
        "print(c.get('b'))"
    )
    mine = ResponseCache(path)
    mine.put("b", {"option": "Navigate(sink)"})
    out = subprocess.run([sys.executable, "-c", child, str(path)], capture_output=True,
                         text=True, check=True).stdout
    assert "Navigate(sink)" in out  # the child saw what this process wrote
    assert mine.get("a") == {"option": "Pick(apple)"}  # and this one sees the child's entry
    assert set(json.loads(path.read_text())) == {"a", "b"}


def test_corrupt_cache_file_is_reported(tmp_path):
    path = tmp_path / "cache.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        ResponseCache(path)
