"""`serve-llm`: an OpenAI-compatible HTTP server around the local model, for shared use."""

from __future__ import annotations

import json
import logging
import select
import socket
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from when2ask_manip.planner.grammar import parse_choice_grammar
from when2ask_manip.planner.local_model import LocalModel
from when2ask_manip.planner.option_tree import SCORINGS
from when2ask_manip.planner.prompts import Message

log = logging.getLogger(__name__)

# Server limits: one request cannot hold the model (and its lock) for long, nor the memory.
MAX_TOKENS_LIMIT = 256  # most tokens one request may generate; more is a 400
REQUEST_TIME_LIMIT_S = 30.0  # generation stops here (finish_reason "length")
MAX_BODY_BYTES = 1_000_000  # larger bodies are a 413, unread
SOCKET_TIMEOUT_S = 10.0  # headers or a body that stall this long: the connection is dropped
MODEL_ALIASES = ("default",)  # names that mean "the one model here" (the planner's default)


def _client_gone(sock: socket.socket) -> bool:
    """Whether the peer has closed its end (readable with nothing to read)."""
    try:
        readable, _, _ = select.select([sock], [], [], 0)
        return bool(readable) and sock.recv(1, socket.MSG_PEEK) == b""
    except (OSError, ValueError):
        return True


class _Handler(BaseHTTPRequestHandler):
    server: LLMServer  # type: ignore[assignment]
    protocol_version = "HTTP/1.1"
    timeout = SOCKET_TIMEOUT_S  # applied to the connection: stalled headers or bodies end it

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
        body = self._read_body()
        if body is None:
            return
        route = self.path.rstrip("/")
        try:
            if route not in _ROUTES:
                self._error(404, f"no route {self.path}; POST routes: {sorted(_ROUTES)}")
                return
            model = body.get("model")
            if model is not None and model not in (self.server.model.name, *MODEL_ALIASES):
                self._error(404, f"model {model!r} not found; this server serves "
                                 f"{self.server.model.name!r} (or {', '.join(MODEL_ALIASES)})")
                return
            handler = getattr(self.server, _ROUTES[route])
            stream = body.get("stream", False)
            if not isinstance(stream, bool):
                self._error(400, f"stream={stream!r} is not allowed; it must be true or false")
            elif stream:
                self._stream(handler, body, chat=_ROUTES[route] == "chat")
            else:
                self._send(200, handler(body, lambda: _client_gone(self.connection)))
        except ValueError as err:
            if self._streaming:  # the 200 and some events are out: end the stream instead
                log.warning("stream ended by an error: %s", err)
                return
            self._error(400, str(err))

    _streaming = False

    def _event(self, payload: dict | str) -> None:
        data = payload if isinstance(payload, str) else json.dumps(payload)
        self.wfile.write(f"data: {data}\n\n".encode())
        self.wfile.flush()

    def _stream(self, handler, body: dict, chat: bool) -> None:
        """The answer as server-sent events in OpenAI's chunk format: the text as it is
        generated (chat: each choice's `delta`, its role first; completions: `text`), a last
        chunk with the finish reason (and the usage if stream_options.include_usage), then
        `[DONE]`. A bad request is still a 400: the 200 goes out with the first text."""
        options = body.get("stream_options") or {}
        if not isinstance(options, dict):
            raise ValueError(f"stream_options must be an object, not {type(options).__name__}")
        if body.get("echo"):
            raise ValueError("stream with echo is not supported here; ask without stream")
        kind = "chat.completion.chunk" if chat else "text_completion"
        meta = {"id": f"w2a-{time.time_ns()}", "object": kind, "created": int(time.time()),
                "model": self.server.model.name}
        sent: list[str] = []

        def chunk(delta: dict | None = None, text: str | None = None,
                  finish: str | None = None) -> dict:
            choice: dict = {"index": 0, "finish_reason": finish}
            if chat:
                choice["delta"] = delta or {}
            else:
                choice.update(text=text or "", logprobs=None)
            return {**meta, "choices": [choice]}

        def start() -> None:
            if not self._streaming:
                self._streaming = True
                self.close_connection = True  # the stream's end is the connection's
                self.send_response(200)
                self.send_header("Content-Type", "text/event-stream")
                self.send_header("Cache-Control", "no-cache")
                self.send_header("Connection", "close")
                self.end_headers()
                if chat:
                    self._event(chunk({"role": "assistant", "content": ""}))

        def on_text(piece: str) -> None:
            start()
            sent.append(piece)
            self._event(chunk({"content": piece}) if chat else chunk(text=piece))

        try:
            reply = handler(body, lambda: _client_gone(self.connection), on_text)
            start()
            choice = reply["choices"][0]
            text = choice["message"]["content"] if chat else choice["text"]
            rest = text[len("".join(sent)):]  # a guided choice is one piece, sent here
            if rest:
                on_text(rest)
            self._event(chunk(finish=choice["finish_reason"]))
            if options.get("include_usage"):
                self._event({**meta, "choices": [], "usage": reply["usage"]})
            self._event("[DONE]")
        except (BrokenPipeError, ConnectionResetError):
            log.info("stream client gone")

    def _read_body(self) -> dict | None:
        """The request's JSON object, or None after answering a 4xx (and, where the body is
        left unread, dropping the connection)."""
        raw = self.headers.get("Content-Length", "0")
        try:
            length = int(raw)
            if length < 0:
                raise ValueError
        except ValueError:
            self.close_connection = True
            self._error(400, f"Content-Length {raw!r} is not allowed; it must be an int >= 0")
            return None
        if length > MAX_BODY_BYTES:
            self.close_connection = True
            self._error(413, f"request body of {length} bytes; the limit is {MAX_BODY_BYTES}")
            return None
        try:
            data = self.rfile.read(length)
        except TimeoutError:
            self.close_connection = True
            self._error(408, f"the body did not arrive within {SOCKET_TIMEOUT_S:.0f} s")
            return None
        if len(data) < length:
            self.close_connection = True
            return None  # the client hung up mid-body: nobody to answer
        try:
            body = json.loads(data or b"{}")
        except (ValueError, UnicodeDecodeError) as err:
            self._error(400, f"request body is not JSON: {err}")
            return None
        if not isinstance(body, dict):
            self._error(400, f"request body must be a JSON object, not {type(body).__name__}")
            return None
        return body


_ROUTES = {"/v1/chat/completions": "chat", "/chat/completions": "chat",
           "/v1/completions": "complete", "/completions": "complete"}


def _max_tokens(body: dict, default: int = 16, allow_zero: bool = False) -> int:
    """The request's max_tokens, checked: an int in [1 (0 with echo), MAX_TOKENS_LIMIT]."""
    value = body.get("max_tokens", default)
    if value is None:
        return default
    low = 0 if allow_zero else 1
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= \
            MAX_TOKENS_LIMIT:
        raise ValueError(f"max_tokens={value!r} is not allowed; it must be an int in "
                         f"[{low}, {MAX_TOKENS_LIMIT}] (this server's limit)")
    return value


class LLMServer(ThreadingHTTPServer):
    """Serves /v1/models, /v1/chat/completions (with vLLM's `guided_choice`, or llama.cpp's
    `grammar` when it is a choice among strings: the choice is made by `LocalModel.score`
    with `scoring`) and /v1/completions (greedy) from one
    LocalModel, within the limits above; `stream: true` answers as server-sent events.

    The socket is bound when it is made, so that a busy port fails before a model loads:
    pass model=None and set `.model` afterwards."""

    daemon_threads = True
    # The listen backlog (socketserver's default is 5): a burst of concurrent clients on a
    # busy machine was reset at connect before the accept loop caught up.
    request_queue_size = 128

    def __init__(self, model: LocalModel | None, host: str = "127.0.0.1", port: int = 8000,
                 scoring: str = "branch") -> None:
        if scoring not in SCORINGS:
            raise ValueError(f"scoring={scoring!r}; allowed: {SCORINGS}")
        try:
            super().__init__((host, port), _Handler)
        except OSError as err:
            raise ValueError(f"cannot listen on {host}:{port}: {err.strerror or err}") from err
        self.model = model
        self.scoring = scoring

    def chat(self, body: dict, client_gone=lambda: False, on_text=None) -> dict:
        messages = _messages(body.get("messages"))
        choices = body.get("guided_choice")
        if body.get("grammar") is not None:  # llama.cpp's field: a choice grammar only
            if choices is not None:
                raise ValueError("give guided_choice or grammar, not both")
            choices = parse_choice_grammar(body["grammar"])
        if choices is not None:
            if not isinstance(choices, list) or not choices or not all(
                    isinstance(c, str) for c in choices):
                raise ValueError("guided_choice must be a non-empty list of strings")
            scores, n_prompt = self.model.score(messages, choices, self.scoring)
            text, n_completion = choices[max(range(len(scores)), key=scores.__getitem__)], 1
            finish = "stop"
        else:
            text, n_prompt, n_completion, finish = self._generate(
                messages, _max_tokens(body), client_gone, on_text)
        return self._completion("chat.completion", {"index": 0, "finish_reason": finish,
                                "message": {"role": "assistant", "content": text}},
                                n_prompt, n_completion)

    def complete(self, body: dict, client_gone=lambda: False, on_text=None) -> dict:
        """Greedy text, or with echo=true the prompt's own token log-probabilities (the OpenAI
        legacy `logprobs` object; max_tokens=1 adds the greedy next token after them), which
        clients use to score candidate answers on servers without guided choice."""
        prompt = body.get("prompt")
        if not isinstance(prompt, str):
            raise ValueError(f"prompt must be a string, not {type(prompt).__name__}")
        max_tokens = _max_tokens(body, allow_zero=bool(body.get("echo")))
        if body.get("echo"):
            if max_tokens > 1:
                raise ValueError(f"max_tokens={max_tokens} with echo is not supported here; "
                                 "use 0 (the prompt only) or 1 (and the next token)")
            tokens, logprobs, offsets = self.model.prompt_logprobs(prompt, max_tokens == 1)
            choice = {"index": 0, "text": prompt + "".join(tokens[len(tokens) - max_tokens:])
                      if max_tokens else prompt, "finish_reason": "length",
                      "logprobs": {"tokens": tokens, "token_logprobs": logprobs,
                                   "text_offset": offsets}}
            return self._completion("text_completion", choice, len(tokens) - max_tokens,
                                    max_tokens)
        messages: list[Message] = [{"role": "user", "content": prompt}]
        text, n_prompt, n_completion, finish = self._generate(messages, max_tokens, client_gone,
                                                              on_text)
        return self._completion("text_completion", {"index": 0, "text": text,
                                "finish_reason": finish}, n_prompt, n_completion)

    def _generate(self, messages: list[Message], max_tokens: int, client_gone, on_text=None
                  ) -> tuple[str, int, int, str]:
        """Greedy text that stops at the time limit or when the client has gone (`on_text`:
        its pieces as they are generated, LocalModel.generate)."""
        deadline = time.monotonic() + REQUEST_TIME_LIMIT_S
        cut = []

        def should_stop() -> bool:
            if time.monotonic() > deadline or client_gone():
                cut.append(True)
                return True
            return False

        text, n_prompt, n_completion = self.model.generate(messages, max_tokens, should_stop,
                                                           on_text)
        finish = "length" if cut or n_completion >= max_tokens else "stop"
        return text, n_prompt, n_completion, finish

    def _completion(self, kind: str, choice: dict, n_prompt: int, n_completion: int) -> dict:
        return {"id": f"w2a-{time.time_ns()}", "object": kind, "created": int(time.time()),
                "model": self.model.name, "choices": [choice],
                "usage": {"prompt_tokens": n_prompt, "completion_tokens": n_completion,
                          "total_tokens": n_prompt + n_completion}}


ROLES = ("system", "user", "assistant")


def _messages(messages: object) -> list[Message]:
    """The chat messages, checked field by field (a 400 names the first bad one)."""
    if not isinstance(messages, list) or not messages:
        raise ValueError("messages must be a non-empty list of {role, content} objects, not "
                         f"{type(messages).__name__}")
    for k, m in enumerate(messages):
        if not isinstance(m, dict):
            raise ValueError(f"messages[{k}] must be a {{role, content}} object, not "
                             f"{type(m).__name__}")
        if m.get("role") not in ROLES:
            raise ValueError(f"messages[{k}].role={m.get('role')!r}; allowed: {ROLES}")
        if not isinstance(m.get("content"), str):
            raise ValueError(f"messages[{k}].content must be a string, not "
                             f"{type(m.get('content')).__name__} (content-part lists are not "
                             "supported)")
    if messages[-1]["role"] != "user":
        raise ValueError("the last message must be the user's")
    return messages  # type: ignore[return-value]
