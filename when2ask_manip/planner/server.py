"""`serve-llm`: an OpenAI-compatible HTTP server around the local model, for shared use."""

from __future__ import annotations

import json
import logging
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from when2ask_manip.planner.local_model import LocalModel
from when2ask_manip.planner.option_tree import SCORINGS
from when2ask_manip.planner.prompts import Message

log = logging.getLogger(__name__)


class _Handler(BaseHTTPRequestHandler):
    server: LLMServer  # type: ignore[assignment]
    protocol_version = "HTTP/1.1"

    def log_message(self, fmt: str, *args) -> None:  # route to logging, not stderr
        log.info("%s %s", self.address_string(), fmt % args)

    def _send(self, code: int, payload: dict) -> None:
        body = json.dumps(payload).encode()
        self.send_response(code)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def _error(self, code: int, message: str) -> None:
        self._send(code, {"error": {"message": message, "type": "invalid_request_error"}})

    def do_GET(self) -> None:  # noqa: N802 (http.server's naming)
        if self.path.rstrip("/") in ("/v1/models", "/models"):
            self._send(200, {"object": "list", "data": [
                {"id": self.server.model.name, "object": "model", "owned_by": "when2ask-manip"}]})
        elif self.path.rstrip("/") in ("/health", ""):
            self._send(200, {"status": "ok"})
        else:
            self._error(404, f"no route {self.path}")

    def do_POST(self) -> None:  # noqa: N802
        try:
            length = int(self.headers.get("Content-Length", "0"))
            body = json.loads(self.rfile.read(length) or b"{}")
        except (ValueError, json.JSONDecodeError) as err:
            self._error(400, f"request body is not JSON: {err}")
            return
        route = self.path.rstrip("/")
        try:
            if route in ("/v1/chat/completions", "/chat/completions"):
                self._send(200, self.server.chat(body))
            elif route in ("/v1/completions", "/completions"):
                self._send(200, self.server.complete(body))
            else:
                self._error(404, f"no route {self.path}")
        except ValueError as err:
            self._error(400, str(err))


class LLMServer(ThreadingHTTPServer):
    """Serves /v1/models, /v1/chat/completions (with vLLM's `guided_choice`: the choice is
    made by `LocalModel.score` with `scoring`) and /v1/completions (greedy) from one
    LocalModel."""

    daemon_threads = True

    def __init__(self, model: LocalModel, host: str = "127.0.0.1", port: int = 8000,
                 scoring: str = "branch") -> None:
        if scoring not in SCORINGS:
            raise ValueError(f"scoring={scoring!r}; allowed: {SCORINGS}")
        super().__init__((host, port), _Handler)
        self.model = model
        self.scoring = scoring

    def chat(self, body: dict) -> dict:
        messages = body.get("messages")
        if not isinstance(messages, list) or not messages or not all(
                isinstance(m, dict) and {"role", "content"} <= set(m) for m in messages):
            raise ValueError("messages must be a non-empty list of {role, content} objects")
        if messages[-1]["role"] != "user":
            raise ValueError("the last message must be the user's")
        choices = body.get("guided_choice")
        if choices is not None:
            if not isinstance(choices, list) or not all(isinstance(c, str) for c in choices):
                raise ValueError("guided_choice must be a list of strings")
            scores, n_prompt = self.model.score(messages, choices, self.scoring)
            text, n_completion = choices[max(range(len(scores)), key=scores.__getitem__)], 1
        else:
            text, n_prompt, n_completion = self.model.generate(
                messages, int(body.get("max_tokens") or 16))
        return self._completion("chat.completion", {"index": 0, "finish_reason": "stop",
                                "message": {"role": "assistant", "content": text}},
                                n_prompt, n_completion)

    def complete(self, body: dict) -> dict:
        """Greedy text, or with echo=true and max_tokens=0 the prompt's own token
        log-probabilities (the OpenAI legacy `logprobs` object), which clients use to score
        candidate answers on servers without guided choice."""
        prompt = body.get("prompt")
        if not isinstance(prompt, str):
            raise ValueError("prompt must be a string")
        if body.get("echo") and not body.get("max_tokens"):
            tokens, logprobs, offsets = self.model.prompt_logprobs(prompt)
            choice = {"index": 0, "text": prompt, "finish_reason": "length",
                      "logprobs": {"tokens": tokens, "token_logprobs": logprobs,
                                   "text_offset": offsets}}
            return self._completion("text_completion", choice, len(tokens), 0)
        messages: list[Message] = [{"role": "user", "content": prompt}]
        text, n_prompt, n_completion = self.model.generate(messages,
                                                           int(body.get("max_tokens") or 16))
        return self._completion("text_completion", {"index": 0, "text": text,
                                "finish_reason": "stop"}, n_prompt, n_completion)

    def _completion(self, kind: str, choice: dict, n_prompt: int, n_completion: int) -> dict:
        return {"id": f"w2a-{time.time_ns()}", "object": kind, "created": int(time.time()),
                "model": self.model.name, "choices": [choice],
                "usage": {"prompt_tokens": n_prompt, "completion_tokens": n_completion,
                          "total_tokens": n_prompt + n_completion}}
