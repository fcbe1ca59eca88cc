"""The HTTP backend against llama.cpp's own OpenAI-compatible server (llama-cpp-python[server])
serving the bundled GGUF: the grammar path constrains; the log-probability path is refused,
since that server's echo log-probabilities are one position off. Skipped without llama_cpp;
run with `pytest -m llamacpp`."""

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
from when2ask_manip.planner.http_client import EchoMisaligned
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


def test_its_echo_log_probabilities_are_one_position_off_and_the_client_says_so(llama_server):
    """llama-cpp-python's echo gives, at each position, the distribution of the *next* token:
    checked against the local model (the same GGUF weights, dequantized to float32), whose
    log-probability of token i+1 is the server's top alternative for it at i. The client sees
    this from the reply alone and refuses to score with it, naming the grammar path."""
    import urllib.request as request

    prompt = "Observation: ['robot is holding the apple', 'robot is near the sink']\nNext skill:"
    text = prompt + " Navigate(table)"
    body = json.dumps({"prompt": text, "max_tokens": 1, "echo": True, "logprobs": 3,
                       "temperature": 0.0}).encode()
    req = request.Request(llama_server + "/completions", data=body,
                          headers={"Content-Type": "application/json"})
    with request.urlopen(req, timeout=120) as reply:
        lp = json.loads(reply.read())["choices"][0]["logprobs"]
    tokens, local, offsets = LocalModel(dtype="float32").prompt_logprobs(text)
    assert lp["tokens"][:len(tokens)] == tokens and lp["text_offset"][:len(offsets)] == offsets
    shifted = [(lp["top_logprobs"][i][tokens[i + 1]], local[i + 1])
               for i in range(len(tokens) - 1) if tokens[i + 1] in (lp["top_logprobs"][i] or {})]
    assert len(shifted) >= 5
    assert all(abs(remote - want) < 0.2 for remote, want in shifted), shifted
    planner = Planner(PlannerConfig(backend="http", base_url=llama_server, tuned=False,
                                    http_scoring="logprobs", timeout_s=120))
    with pytest.raises(EchoMisaligned, match="one position off.*--http-scoring grammar"):
        planner.plan(CLEAR[3])


def test_the_default_guided_choice_is_ignored_there_and_the_planner_says_so(llama_server, caplog):
    """llama.cpp's server drops guided_choice: with the tuned prompt the base model echoes its
    instruction, which the planner counts as unconstrained and reports (mode, one warning)."""
    planner = Planner(PlannerConfig(backend="http", base_url=llama_server, timeout_s=120))
    with caplog.at_level("WARNING", logger="when2ask_manip.planner.planner"):
        for facts in CLEAR[:2]:
            planner.plan(facts)
    assert planner.unconstrained_replies >= 1
    assert planner.mode == "generate (the server ignored guided_choice)"
    assert sum("--http-scoring grammar" in r.getMessage() for r in caplog.records) == 1
