"""Planner tests run offline, as the machine has no model hub."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["TRANSFORMERS_OFFLINE"] = "1"


@pytest.fixture(scope="session")
def served():
    """A real `serve-llm` subprocess on 127.0.0.1 (a free port); yields its /v1 URL."""
    proc = subprocess.Popen([sys.executable, "-m", "when2ask_manip.cli", "serve-llm",
                             "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    try:
        line = proc.stdout.readline()
        match = re.search(r"http://127\.0\.0\.1:(\d+)/v1", line)
        assert match, f"serve-llm printed {line!r}"
        yield match.group(0)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
