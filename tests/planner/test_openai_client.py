"""The official `openai` Python client against `serve-llm` on 127.0.0.1 (the bundled model):
chat, streamed chat, `guided_choice` and completions, streamed or not, agree."""

from __future__ import annotations

import pytest

openai = pytest.importorskip("openai")  # a test dependency (pip install -e ".[test]")

MESSAGES = [{"role": "user", "content": "Tell me a story."}]  # several tokens long


@pytest.fixture(scope="module")
def client(served):
    return openai.OpenAI(base_url=served, api_key="unused", max_retries=0, timeout=120)


def test_chat(client):
    reply = client.chat.completions.create(model="default", messages=MESSAGES, max_tokens=6)
    assert reply.choices[0].message.role == "assistant"
    assert reply.choices[0].message.content and reply.usage.completion_tokens <= 6


def test_streamed_chat_is_the_chat_in_pieces(client):
    plain = client.chat.completions.create(model="default", messages=MESSAGES, max_tokens=6)
    chunks = list(client.chat.completions.create(model="default", messages=MESSAGES,
                                                 max_tokens=6, stream=True,
                                                 stream_options={"include_usage": True}))
    assert chunks[0].choices[0].delta.role == "assistant"
    pieces = [c.choices[0].delta.content or "" for c in chunks if c.choices]
    assert sum(bool(p) for p in pieces) >= 2  # streamed as it was generated, not in one go
    assert "".join(pieces) == plain.choices[0].message.content  # greedy: the same text
    finishes = [c.choices[0].finish_reason for c in chunks if c.choices]
    assert finishes[-1] == plain.choices[0].finish_reason and not any(finishes[:-1])
    assert chunks[-1].usage.completion_tokens == plain.usage.completion_tokens


@pytest.mark.parametrize("stream", [False, True])
def test_guided_choice(client, stream):
    choices = ["Navigate(table)", "Pick(apple)", "Place(apple, sink)"]
    reply = client.chat.completions.create(
        model="default", messages=[{"role": "user", "content": "The robot holds the apple "
                                    "at the sink. Next skill?"}],
        stream=stream, extra_body={"guided_choice": choices})
    text = "".join(c.choices[0].delta.content or "" for c in reply if c.choices) if stream \
        else reply.choices[0].message.content
    assert text in choices


@pytest.mark.parametrize("stream", [False, True])
def test_completions(client, stream):
    plain = client.completions.create(model="default", prompt="One, two,", max_tokens=4)
    if not stream:
        assert plain.choices[0].text and plain.object == "text_completion"
        return
    chunks = list(client.completions.create(model="default", prompt="One, two,", max_tokens=4,
                                            stream=True))
    assert "".join(c.choices[0].text for c in chunks) == plain.choices[0].text
    assert chunks[-1].choices[0].finish_reason == plain.choices[0].finish_reason


def test_a_bad_streamed_request_is_still_a_400_naming_the_field(client):
    with pytest.raises(openai.BadRequestError, match="max_tokens=0"):
        client.chat.completions.create(model="default", messages=MESSAGES, max_tokens=0,
                                       stream=True)
    with pytest.raises(openai.BadRequestError, match="stream with echo"):
        client.completions.create(model="default", prompt="x", max_tokens=0, echo=True,
                                  stream=True)
    with pytest.raises(openai.BadRequestError, match="stream='yes' is not allowed"):
        client.chat.completions.create(model="default", messages=MESSAGES,
                                       extra_body={"stream": "yes"})
