"""`serve-llm` on 127.0.0.1 with the bundled model: a 4xx naming the field for every malformed
request, its limits, a busy port as one line, and a bounded load test with hostile requests."""

from __future__ import annotations

import http.client
import json
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from urllib.parse import urlparse

import pytest

from when2ask_manip.planner.server import MAX_BODY_BYTES, MAX_TOKENS_LIMIT

GOOD = {"model": "default", "max_tokens": 4,
        "messages": [{"role": "user", "content": "Say one word."}]}


def _post(url: str, route: str, body: object, timeout: float = 60.0,
          headers: dict | None = None) -> tuple[int, dict]:
    u = urlparse(url)
    conn = http.client.HTTPConnection(u.hostname, u.port, timeout=timeout)
    try:
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        conn.request("POST", f"/v1/{route}", data, {"Content-Type": "application/json",
                                                     **(headers or {})})
        reply = conn.getresponse()
        return reply.status, json.loads(reply.read() or b"{}")
    finally:
        conn.close()


def _chat(messages) -> dict:
    return {**GOOD, "messages": messages}


@pytest.mark.parametrize("body, status, names", [
    ([1, 2], 400, "must be a JSON object, not list"),
    (None, 400, "must be a JSON object, not NoneType"),
    (_chat([{"role": "user", "content": 7}]), 400, "messages[0].content must be a string"),
    (_chat([{"role": "user", "content": None}]), 400, "messages[0].content"),
    (_chat([{"role": "user", "content": [{"type": "text", "text": "hi"}]}]), 400,
     "content-part lists are not supported"),
    (_chat([{"role": "robot", "content": "hi"}]), 400, "messages[0].role='robot'"),
    (_chat("hi"), 400, "messages must be a non-empty list"),
    ({**GOOD, "max_tokens": [1]}, 400, "max_tokens=[1] is not allowed"),
    ({**GOOD, "max_tokens": 10**9}, 400, f"[1, {MAX_TOKENS_LIMIT}]"),
    ({**GOOD, "max_tokens": 0}, 400, "max_tokens=0"),
    ({**GOOD, "model": "gpt-9"}, 404, "model 'gpt-9' not found"),
    ({**GOOD, "guided_choice": []}, 400, "guided_choice must be a non-empty list"),
    ({**GOOD, "grammar": "root ::= [a-z]+"}, 400, "grammar: only a choice among string"),
    ({**GOOD, "grammar": 'root ::= "a"', "guided_choice": ["a"]}, 400, "not both"),
])
def test_malformed_requests_get_a_4xx_naming_the_field(served, body, status, names):
    code, reply = _post(served, "chat/completions", body)
    assert code == status and names in reply["error"]["message"], reply


def test_completion_fields_and_routes(served):
    code, reply = _post(served, "completions", {"prompt": 3})
    assert code == 400 and "prompt must be a string, not int" in reply["error"]["message"]
    code, reply = _post(served, "completions", {"prompt": "a", "max_tokens": 1000})
    assert code == 400 and "max_tokens=1000" in reply["error"]["message"]
    code, reply = _post(served, "nowhere", GOOD)
    assert code == 404 and "no route" in reply["error"]["message"]
    code, reply = _post(served, "chat/completions", GOOD)
    assert code == 200 and reply["usage"]["completion_tokens"] <= 4


def test_echo_log_probabilities_with_zero_or_one_new_token(served):
    """max_tokens 0 (vLLM, OpenAI) and 1 (what the client sends, as llama.cpp's server takes 0
    as unlimited) give the same prompt log-probabilities; 1 adds the next token after them."""
    prompt = "Next skill: Pick(apple)"
    replies = []
    for n in (0, 1):
        code, reply = _post(served, "completions", {"prompt": prompt, "max_tokens": n,
                                                    "echo": True, "logprobs": 1})
        assert code == 200, reply
        replies.append(reply["choices"][0]["logprobs"])
    zero, one = replies
    assert one["token_logprobs"][:-1] == zero["token_logprobs"]
    assert one["text_offset"][:-1] == zero["text_offset"]
    assert one["text_offset"][-1] == len(prompt) and one["token_logprobs"][-1] <= 0.0
    code, reply = _post(served, "completions", {"prompt": prompt, "max_tokens": 2,
                                                "echo": True, "logprobs": 1})
    assert code == 400 and "max_tokens=2 with echo" in reply["error"]["message"]


@pytest.mark.parametrize("length, status, names", [
    ("-1", 400, "Content-Length '-1' is not allowed"),
    ("abc", 400, "Content-Length 'abc'"),
    (str(10**9), 413, f"the limit is {MAX_BODY_BYTES}"),
])
def test_bad_content_lengths(served, length, status, names):
    u = urlparse(served)
    with socket.create_connection((u.hostname, u.port), timeout=30) as s:
        s.sendall(f"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Length: {length}"
                  "\r\n\r\n{}".encode())
        reply = _read_response(s)
    assert reply.startswith(f"HTTP/1.1 {status}") and names in reply


def _read_response(s: socket.socket) -> str:
    """The whole HTTP response: headers and body can come in separate segments."""
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = s.recv(65536)
        if not chunk:
            return data.decode()
        data += chunk
    head, body = data.split(b"\r\n\r\n", 1)
    length = next((int(line.split(b":", 1)[1]) for line in head.split(b"\r\n")
                   if line.lower().startswith(b"content-length:")), 0)
    while len(body) < length:
        chunk = s.recv(65536)
        if not chunk:
            break
        body += chunk
    return (head + b"\r\n\r\n" + body).decode()


def test_a_busy_port_is_one_line_before_the_model_loads(served):
    port = urlparse(served).port
    proc = subprocess.run([sys.executable, "-m", "when2ask_manip.cli", "serve-llm", "--port",
                           str(port)], capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr  # no model-loading output
    assert f"cannot listen on 127.0.0.1:{port}" in lines[0]


@pytest.mark.slow
def test_load_50_concurrent_requests_with_hostile_ones_interleaved(served):
    """Every well-formed request is answered within 60 s while stalled bodies, oversized
    max_tokens and wrong types arrive among them; the server is up at the end."""
    u = urlparse(served)
    stalled = []
    for _ in range(5):  # a Content-Length larger than what is sent, left open
        s = socket.create_connection((u.hostname, u.port), timeout=30)
        s.sendall(b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Length: 500\r\n"
                  b"\r\n{\"messages\": ")
        stalled.append(s)
    choice = {**GOOD, "guided_choice": ["Navigate(table)", "Pick(apple)", "Place(apple, sink)"]}
    hostile = [{**GOOD, "max_tokens": 10**9}, [1], _chat([{"role": "user", "content": 5}]),
               {**GOOD, "model": "nope"}]
    jobs = []
    for k in range(50):
        jobs.append(("good", choice if k % 2 else GOOD))
        if k % 5 == 0:
            jobs.append(("bad", hostile[(k // 5) % len(hostile)]))
    t0 = time.monotonic()

    def run(job):
        kind, body = job
        start = time.monotonic()
        code, _ = _post(served, "chat/completions", body, timeout=90)
        return kind, code, time.monotonic() - start

    with ThreadPoolExecutor(max_workers=16) as pool:
        results = list(pool.map(run, jobs))
    good = [r for r in results if r[0] == "good"]
    assert len(good) == 50 and all(code == 200 for _, code, _ in good)
    assert max(dt for _, _, dt in good) < 60.0, max(dt for _, _, dt in good)
    assert all(400 <= code < 500 for kind, code, _ in results if kind == "bad")
    # The stalled connections were dropped by the server's socket timeout.
    for s in stalled:
        s.settimeout(30)
        data = s.recv(65536)
        assert data == b"" or data.startswith(b"HTTP/1.1 408"), data[:80]
        s.close()
    u_health = http.client.HTTPConnection(u.hostname, u.port, timeout=10)
    u_health.request("GET", "/health")
    assert u_health.getresponse().status == 200
    u_health.close()
    assert time.monotonic() - t0 < 300
