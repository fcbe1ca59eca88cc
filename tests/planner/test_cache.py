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


@pytest.mark.parametrize("text, problem", [("{not json", "not valid JSON"),
                                           ("[1, 2]", "a JSON list"), ("null", "a JSON NoneType"),
                                           ("\udcff", "not valid JSON")])
def test_a_corrupt_cache_file_is_set_aside_and_the_cache_starts_afresh(tmp_path, text, problem):
    path = tmp_path / "cache.json"
    path.write_bytes(b"\xff\xfe" if text == "\udcff" else text.encode())
    with pytest.warns(UserWarning, match=f"{problem}.*moved it to .*cache.json.corrupt-"):
        cache = ResponseCache(path)
    assert len(cache) == 0 and not path.exists()
    (aside,) = tmp_path.glob("cache.json.corrupt-*")
    assert aside.read_bytes() == (b"\xff\xfe" if text == "\udcff" else text.encode())
    cache.put("k", {"option": "Pick(apple)"})
    assert json.loads(path.read_text()) == {"k": {"option": "Pick(apple)"}}


def test_a_cache_that_goes_bad_mid_run_is_not_fatal(tmp_path):
    path = tmp_path / "cache.json"
    cache = ResponseCache(path)
    cache.put("a", {"option": "Pick(apple)"})
    path.write_text("garbage")  # e.g. another tool overwrote it
    with pytest.warns(UserWarning, match="set aside|moved it"):
        assert cache.get("b") is None
    cache.put("b", {"option": "Place(apple, sink)"})
    assert set(json.loads(path.read_text())) == {"a", "b"}  # what this process knew survives


def test_wrong_typed_entries_are_dropped(tmp_path):
    path = tmp_path / "cache.json"
    path.write_text(json.dumps({"a": {"option": "Pick(apple)"}, "b": 3, "c": None}))
    with pytest.warns(UserWarning, match="dropped 2 entries"):
        cache = ResponseCache(path)
    assert cache.get("a") == {"option": "Pick(apple)"} and len(cache) == 1
