"""A minimal OpenAI-compatible HTTP client (vLLM, llama.cpp server, Ollama, serve-llm)."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request

from when2ask_manip.planner.prompts import Message


class PlannerUnavailable(RuntimeError):
    """The LLM server could not be reached, or answered something that is not a completion."""


class OpenAIClient:
    """POSTs /v1/chat/completions with bounded retries and exponential backoff."""

    def __init__(self, base_url: str, model: str, api_key: str | None = None,
                 timeout_s: float = 30.0, retries: int = 2, backoff_s: float = 0.5) -> None:
        if not base_url.startswith(("http://", "https://")):
            raise ValueError(f"base_url={base_url!r}; it must start with http:// or https://")
        self.base_url = base_url.rstrip("/")
        if not self.base_url.endswith("/v1"):
            self.base_url += "/v1"
        self.model, self.api_key = model, api_key
        self.timeout_s, self.retries, self.backoff_s = timeout_s, retries, backoff_s

    def chat(self, messages: list[Message], max_tokens: int = 16,
             guided_choice: list[str] | None = None, grammar: str | None = None
             ) -> tuple[str, dict]:
        """(reply text, usage). guided_choice is vLLM's constrained-choice extension, grammar
        llama.cpp's (GBNF); servers that do not know them ignore them and the reply is parsed
        as free text."""
        body = {"model": self.model, "messages": messages, "max_tokens": max_tokens,
                "temperature": 0.0, "seed": 0}
        if guided_choice:
            body["guided_choice"] = guided_choice
        if grammar:
            body["grammar"] = grammar
        reply = self._post("/chat/completions", body)
        try:
            text = reply["choices"][0]["message"]["content"]
            if not isinstance(text, str):
                raise TypeError("content is not a string")
        except (KeyError, IndexError, TypeError) as err:
            raise PlannerUnavailable(
                f"LLM server at {self.base_url} answered JSON that is not a chat completion "
                f"({err}): {json.dumps(reply)[:200]}") from err
        return text, reply.get("usage", {}) or {}

    def score(self, prompt: str, candidates: list[str]) -> tuple[list[float], int]:
        """Log-likelihood of each candidate after a plain-text prompt, from /v1/completions
        with echo=true, logprobs=3 (llama.cpp's server, vLLM, serve-llm). max_tokens is 1, not
        0: llama.cpp's server takes 0 as "no limit" and generates to its context length; the
        one token generated after the candidate lies past its end and is not counted."""
        scores, n_prompt = [], 0
        for cand in candidates:
            end = len(prompt) + len(cand)
            reply = self._post("/completions", {"model": self.model, "prompt": prompt + cand,
                                                "max_tokens": 1, "echo": True, "logprobs": 3,
                                                "temperature": 0.0})
            try:
                lp = reply["choices"][0]["logprobs"]
                check_echo_alignment(lp, self.base_url)
                pairs = zip(lp["text_offset"], lp["token_logprobs"], strict=True)
                total = sum(v for off, v in pairs
                            if len(prompt) <= off < end and v is not None)
            except EchoMisaligned:
                raise
            except (KeyError, IndexError, TypeError, ValueError) as err:
                raise PlannerUnavailable(
                    f"LLM server at {self.base_url} gave no prompt log-probabilities ({err}): "
                    f"{json.dumps(reply)[:200]}") from err
            scores.append(float(total))
            n_prompt = max(n_prompt, sum(1 for off in lp["text_offset"] if off < end))
        return scores, n_prompt

    def _post(self, path: str, body: dict) -> dict:
        url = self.base_url + path
        headers = {"Content-Type": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        data = json.dumps(body).encode()
        last: Exception | None = None
        for attempt in range(self.retries + 1):
            if attempt:
                time.sleep(self.backoff_s * 2 ** (attempt - 1))
            request = urllib.request.Request(url, data=data, headers=headers, method="POST")
            try:
                with urllib.request.urlopen(request, timeout=self.timeout_s) as response:
                    raw = response.read()
            except urllib.error.HTTPError as err:
                last = err
                if err.code < 500:  # the request itself is wrong: retrying will not help
                    detail = err.read()[:200].decode(errors="replace")
                    raise PlannerUnavailable(f"LLM server at {url} refused the request: HTTP "
                                             f"{err.code} {detail}") from err
                continue
            except (urllib.error.URLError, TimeoutError, ConnectionError, OSError) as err:
                last = err
                continue
            try:
                return json.loads(raw)
            except json.JSONDecodeError as err:
                raise PlannerUnavailable(f"LLM server at {url} answered non-JSON: "
                                         f"{raw[:200]!r}") from err
        raise PlannerUnavailable(f"LLM server at {url} failed {self.retries + 1} time(s); "
                                 f"last error: {last}") from last


class EchoMisaligned(PlannerUnavailable):
    """The server's echo log-probabilities are not those of the echoed tokens."""


def check_echo_alignment(logprobs: dict, where: str) -> None:
    """Raises EchoMisaligned when a server's echo log-probabilities sit one position off: each
    position's top alternatives then predict the *next* token, not the one they stand beside
    (llama-cpp-python 0.3.38's server does this; its token_logprobs are then the echoed
    token's probability at the following position). Without top alternatives it cannot tell
    and accepts the reply."""
    tokens, tops = logprobs.get("tokens"), logprobs.get("top_logprobs")
    if not tokens or not tops or len(tops) != len(tokens):
        return
    same = ahead = 0
    for i in range(1, len(tokens) - 1):
        top = tops[i]
        if not isinstance(top, dict) or not top:
            continue
        best = max(top, key=top.get)
        same += best == tokens[i]
        ahead += best == tokens[i + 1]
    if ahead >= 3 and ahead > 2 * same:
        raise EchoMisaligned(
            f"LLM server at {where} returns echo log-probabilities one position off (the top "
            f"alternatives at {ahead} positions predict the next token, at {same} their own): "
            "its scores would be wrong; use --http-scoring grammar (llama.cpp) or guided_choice "
            "(vLLM) there")
