"""The HTTP backend against llama.cpp's own OpenAI-compatible server (llama-cpp-python[server])
serving the bundled GGUF: the grammar path constrains, the log-probability path is aligned
with the local model's own scores. Skipped without llama_cpp; run with `pytest -m llamacpp`."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from when2ask_manip.options import Option
from when2ask_manip.planner import Planner, PlannerConfig
from when2ask_manip.planner import vocabulary as V
from when2ask_manip.planner.local_model import BUNDLED_GGUF, LocalModel, bundled_gguf_dir

pytest.importorskip("llama_cpp.server", reason="llama-cpp-python[server] is not installed")
pytestmark = pytest.mark.llamacpp

CLEAR = [[V.NOT_HOLDING], [V.APPLE_VISIBLE, V.APPLE_IN_REACH, V.NOT_HOLDING, V.NEAR_TABLE],
         [V.HOLDING, V.NEAR_TABLE], [V.APPLE_VISIBLE, V.HOLDING, V.NEAR_SINK]]


@pytest.fixture(scope="module")
def llama_server():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [sys.executable, "-m", "llama_cpp.server", "--model",
         str(bundled_gguf_dir() / BUNDLED_GGUF), "--host", "127.0.0.1", "--port", str(port),
         "--n_ctx", "2048", "--n_threads", "2"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}/v1"
    deadline = time.monotonic() + 120
    while True:
        try:
            with urllib.request.urlopen(url + "/models", timeout=2) as reply:
                json.loads(reply.read())
            break
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                pytest.fail("llama_cpp.server did not come up within 120 s")
            time.sleep(0.5)
    yield url
    proc.terminate()
    proc.wait(timeout=30)


def test_the_grammar_path_constrains_llama_cpp(llama_server):
    planner = Planner(PlannerConfig(backend="http", base_url=llama_server, tuned=False,
                                    http_scoring="grammar", timeout_s=120))
    for facts in CLEAR:
        result = planner.plan(facts)
        assert result.raw.strip() in [o.value for o in Option] and not result.fallback
    assert planner.unconstrained_replies == 0 and planner.mode == "score/grammar"


def test_log_probabilities_are_aligned_with_the_local_model(llama_server):
    """The server's echo log-probabilities of each option after a prompt, against the local
    model's own (the same GGUF weights, dequantized to float32): a shift by one position would
    put them nats apart."""
    planner = Planner(PlannerConfig(backend="http", base_url=llama_server, tuned=False,
                                    http_scoring="logprobs", timeout_s=120))
    local = LocalModel(dtype="float32")
    prompt = "Observation: ['robot is holding the apple', 'robot is near the sink']\nNext skill:"
    names = [" " + o.value for o in Option]
    remote, _ = planner._http.score(prompt, names)  # noqa: SLF001 (the client under test)
    for name, value in zip(names, remote, strict=True):
        tokens, logps, offsets = local.prompt_logprobs(prompt + name)
        want = sum(v for o, v in zip(offsets, logps, strict=True)
                   if o >= len(prompt) and v is not None)
        assert value == pytest.approx(want, abs=0.3), (name, value, want)
    result = planner.plan(CLEAR[3])
    assert result.option in Option and not result.fallback
