"""OpenAI-compatible chat-completions reasoner (llama.cpp server, vLLM, Ollama, hosted APIs).

Configured by :class:`LLMConfig` (environment variables ``NAMO_LLM_BASE_URL``, ``NAMO_LLM_MODEL``,
``NAMO_LLM_API_KEY``, ``NAMO_LLM_TIMEOUT``, ``NAMO_LLM_JSON_MODE`` or the matching CLI options). Each call is
time-limited and never retried here; every failure becomes a :class:`ReasonerError` with a one-line reason,
and every reply is validated against the schema before anything is used.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from namo_bt.errors import UserError
from namo_bt.llm.context import FailureContext
from namo_bt.llm.prompt import build_messages
from namo_bt.llm.reasoner import ReasonerError, ReasonerReply, parse_reply_text, validate_reply

DEFAULT_TIMEOUT_S = 20.0
#: Local servers ignore the key, but the client library insists on one.
PLACEHOLDER_KEY = "not-needed"


@dataclass(frozen=True)
class LLMConfig:
    """Where and how to reach the chat-completions endpoint."""

    base_url: str
    model: str
    api_key: str = PLACEHOLDER_KEY
    timeout_s: float = DEFAULT_TIMEOUT_S
    json_mode: bool = False      # send response_format={"type": "json_object"} (not every server supports it)
    temperature: float = 0.0
    max_tokens: int = 512

    @staticmethod
    def from_env(env: Mapping[str, str] | None = None, **overrides: Any) -> LLMConfig | None:
        """Config from ``NAMO_LLM_*`` variables with non-None ``overrides``; None when no base URL is set."""
        env = os.environ if env is None else env
        values: dict[str, Any] = {
            "base_url": env.get("NAMO_LLM_BASE_URL") or None,
            "model": env.get("NAMO_LLM_MODEL") or None,
            "api_key": env.get("NAMO_LLM_API_KEY") or None,
            "timeout_s": env.get("NAMO_LLM_TIMEOUT") or None,
            "json_mode": env.get("NAMO_LLM_JSON_MODE") or None,
        }
        values.update({k: v for k, v in overrides.items() if v is not None})
        if not values["base_url"]:
            return None
        if not values["model"]:
            raise UserError("LLM: a base URL is set but no model (set NAMO_LLM_MODEL or --llm-model)")
        try:
            timeout = float(values["timeout_s"]) if values["timeout_s"] is not None else DEFAULT_TIMEOUT_S
        except ValueError:
            raise UserError(f"LLM: timeout must be a number of seconds, got {values['timeout_s']!r}") from None
        if not timeout > 0:
            raise UserError(f"LLM: timeout must be positive, got {timeout:g}")
        json_mode = values["json_mode"]
        if isinstance(json_mode, str):
            json_mode = json_mode.strip().lower() in ("1", "true", "yes", "on")
        return LLMConfig(base_url=str(values["base_url"]), model=str(values["model"]),
                         api_key=str(values["api_key"] or PLACEHOLDER_KEY), timeout_s=timeout,
                         json_mode=bool(json_mode))


class OpenAIReasoner:
    """Asks a chat-completions endpoint for dependency hypotheses; one HTTP request per :meth:`propose`."""

    def __init__(self, config: LLMConfig):
        import openai  # deferred: only needed when an LLM is configured

        self.config = config
        self.name = f"openai:{config.model}@{config.base_url}"
        self._openai = openai
        self._client = openai.OpenAI(base_url=config.base_url, api_key=config.api_key,
                                     timeout=config.timeout_s, max_retries=0)

    def close(self) -> None:
        self._client.close()

    def _request(self, context: FailureContext) -> str | None:
        o = self._openai
        kwargs: dict[str, Any] = {
            "model": self.config.model,
            "messages": build_messages(context),
            "temperature": self.config.temperature,
            "max_tokens": self.config.max_tokens,
        }
        if self.config.json_mode:
            kwargs["response_format"] = {"type": "json_object"}
        try:
            completion = self._client.chat.completions.create(**kwargs)
        except o.APITimeoutError:
            raise ReasonerError(f"timeout: no reply within {self.config.timeout_s:g} s") from None
        except o.APIConnectionError as exc:
            raise ReasonerError(f"unreachable endpoint {self.config.base_url}: {_cause(exc)}") from None
        except o.APIStatusError as exc:
            raise ReasonerError(f"HTTP error {exc.status_code}: {_short(exc.message)}") from None
        except o.OpenAIError as exc:
            raise ReasonerError(f"client error: {_short(str(exc))}") from None
        except (ValueError, TypeError) as exc:  # undecodable body, unexpected shape
            raise ReasonerError(f"bad response body: {_short(str(exc))}") from None
        choices = getattr(completion, "choices", None) or []
        if not choices or getattr(choices[0], "message", None) is None:
            raise ReasonerError("empty answer: no choices in the response")
        return choices[0].message.content

    def propose(self, context: FailureContext) -> ReasonerReply:
        text = self._request(context)
        return validate_reply(parse_reply_text(text), context, source=self.name)


def _short(text: str, limit: int = 160) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _cause(exc: BaseException) -> str:
    inner = exc.__cause__ or exc.__context__
    return _short(f"{type(inner).__name__}: {inner}" if inner else str(exc))
