"""The HTTP backend's documented outcomes for bad replies and server faults.

A scripted stand-in server on 127.0.0.1 plays each fault; the real server (serve-llm) is tested
in test_llm.py."""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from when2ask_manip.options import Option
from when2ask_manip.planner import Planner, PlannerConfig
from when2ask_manip.planner.http_client import PlannerUnavailable


class _Faulty(BaseHTTPRequestHandler):
    mode = "ok"
    requests = 0

    def log_message(self, *args):
        pass

    def do_POST(self):  # noqa: N802
        type(self).requests += 1
        self.rfile.read(int(self.headers.get("Content-Length", "0")))
        if self.mode == "close":
            self.connection.close()
            return
        if self.mode == "slow":
            time.sleep(2.0)
        if self.mode == "500":
            self.send_response(500)
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        content = {"empty": "", "nonsense": "I like turtles", "ok": "Pick(apple)",
                   "slow": "Pick(apple)", "chatty": "The next skill is Pick(apple)."
                   }.get(self.mode)
        body = b"<html>oops</html>" if self.mode == "notjson" else json.dumps(
            {"choices": [{"message": {"role": "assistant", "content": content}}],
             "usage": {"prompt_tokens": 10, "completion_tokens": 2}}).encode()
        try:
            self.send_response(200)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the client gave up first (the timeout case)


@pytest.fixture
def faulty():
    server = ThreadingHTTPServer(("127.0.0.1", 0), _Faulty)
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    _Faulty.requests = 0
    yield server
    server.shutdown()
    server.server_close()


def _planner(server, **kw) -> Planner:
    url = f"http://127.0.0.1:{server.server_port}/v1"
    kw = {"choice": "generate", "timeout_s": 0.5, "http_retries": 1, **kw}
    return Planner(PlannerConfig(backend="http", base_url=url, **kw))


@pytest.mark.parametrize("mode", ["empty", "nonsense"])
def test_reply_naming_no_option_is_reasked_then_keeps_current(faulty, mode):
    _Faulty.mode = mode
    planner = _planner(faulty, max_retries=2)
    result = planner.plan(["robot is not holding the apple"], current=Option.NAVIGATE_SINK)
    assert result.fallback and result.option is Option.NAVIGATE_SINK
    assert result.attempts == 3 and _Faulty.requests == 3
    assert planner.interactions == 1


def test_a_server_that_ignores_guided_choice_is_reported_once(faulty, caplog):
    """llama.cpp's server drops guided_choice and generates: the reply is still parsed, the
    planner says once that it is not constrained, and its mode says what was used."""
    _Faulty.mode = "chatty"
    planner = _planner(faulty, choice="score")
    assert planner.mode == "score/guided_choice"
    with caplog.at_level("WARNING", logger="when2ask_manip.planner.planner"):
        for facts in (["robot is not holding the apple"], ["robot is holding the apple"]):
            assert planner.plan(facts).option is Option.PICK
    assert planner.unconstrained_replies == 2 and planner.fallbacks == 0
    assert planner.mode == "generate (the server ignored guided_choice)"
    warnings = [r for r in caplog.records if "does not constrain" in r.getMessage()]
    assert len(warnings) == 1 and f":{faulty.server_port}" in warnings[0].getMessage()


def test_fallbacks_are_counted(faulty):
    _Faulty.mode = "nonsense"
    planner = _planner(faulty, max_retries=0)
    planner.plan(["robot is not holding the apple"])
    assert planner.fallbacks == 1


def test_valid_reply(faulty):
    _Faulty.mode = "ok"
    result = _planner(faulty).plan(["robot is not holding the apple"])
    assert result.option is Option.PICK and not result.fallback and result.prompt_tokens == 10


@pytest.mark.parametrize("mode, words", [("500", "failed 2 time"), ("close", "failed 2 time"),
                                         ("slow", "failed 2 time"), ("notjson", "non-JSON")])
def test_server_faults_raise_naming_the_url(faulty, mode, words):
    _Faulty.mode = mode
    planner = _planner(faulty)
    start = time.perf_counter()
    with pytest.raises(PlannerUnavailable, match=words) as err:
        planner.plan(["robot is not holding the apple"])
    assert f"127.0.0.1:{faulty.server_port}" in str(err.value)
    assert time.perf_counter() - start < 5.0  # bounded retries, nothing hangs


def test_unreachable_server():
    planner = Planner(PlannerConfig(backend="http", base_url="http://127.0.0.1:9/v1",
                                    timeout_s=0.5, http_retries=0))
    with pytest.raises(PlannerUnavailable, match="127.0.0.1:9"):
        planner.plan(["robot is not holding the apple"])


def test_bad_planner_config(monkeypatch):
    monkeypatch.delenv("WHEN2ASK_LLM_URL", raising=False)
    with pytest.raises(ValueError, match="backend='grpc'"):
        PlannerConfig(backend="grpc")
    with pytest.raises(ValueError, match="scoring='mean'.*branch"):
        PlannerConfig(scoring="mean")
    with pytest.raises(ValueError, match="server URL"):
        Planner(PlannerConfig(backend="http"))


def test_the_cli_reports_an_unreachable_server_in_one_line(capsys):
    from when2ask_manip.cli import main

    code = main(["plan", "--backend", "http", "--base-url", "http://127.0.0.1:9/v1",
                 "--timeout", "0.5", "--facts", '["robot is not holding the apple"]'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "127.0.0.1:9" in err[0], err


def test_echo_alignment_check_on_hand_made_replies():
    from when2ask_manip.planner.http_client import EchoMisaligned, check_echo_alignment

    tokens = ["A", " b", " c", " d", " e", " f"]
    # Aligned: each position's alternatives include its own token as the best.
    aligned = {"tokens": tokens, "top_logprobs": [None] + [{t: -0.1, " z": -3.0}
                                                         for t in tokens[1:]]}
    check_echo_alignment(aligned, "here")
    # One position off: the best alternative at i is token i+1 (llama-cpp-python's echo).
    off = {"tokens": tokens, "top_logprobs": [None] + [
        {tokens[i + 1]: -0.1, tokens[i]: -9.0} for i in range(1, len(tokens) - 1)] + [{}]}
    with pytest.raises(EchoMisaligned, match="one position off"):
        check_echo_alignment(off, "http://127.0.0.1:1/v1")
    check_echo_alignment({"tokens": tokens, "token_logprobs": [None] * 6}, "here")  # no tops
