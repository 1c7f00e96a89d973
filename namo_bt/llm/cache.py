"""Call accounting and per-context caching around a reasoner.

The LLM is expensive and slow, so each distinct failure context (by :meth:`FailureContext.digest`) is asked at
most once: the outcome, a reply or the reason it failed, is remembered and replayed. Calls are counted and
capped (``max_calls``); a capped or failed call is reported as a :class:`ReasonerError`, never raised further.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

from namo_bt.llm.context import FailureContext
from namo_bt.llm.reasoner import ProposalError, Reasoner, ReasonerError, ReasonerReply

log = logging.getLogger(__name__)


@dataclass
class CachedOutcome:
    reply: ReasonerReply | None
    error: str | None


@dataclass
class CachedReasoner:
    """Wraps ``inner``: counts real calls, caches outcomes per context digest, enforces a call budget."""

    inner: Reasoner
    max_calls: int = 8
    calls: int = 0
    cache_hits: int = 0
    seconds: float = 0.0
    _cache: dict[str, CachedOutcome] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.inner.name

    def propose(self, context: FailureContext) -> ReasonerReply:
        """The (cached) reply for ``context``; raises :class:`ReasonerError` with the reason on failure."""
        key = context.digest()
        outcome = self._cache.get(key)
        if outcome is not None:
            self.cache_hits += 1
            log.debug("%s: cached outcome for context %s", self.name, key[:12])
        else:
            if self.calls >= self.max_calls:
                raise ReasonerError(f"call budget exhausted ({self.max_calls} calls)")
            self.calls += 1
            t0 = time.monotonic()
            try:
                outcome = CachedOutcome(self.inner.propose(context), None)
            except (ReasonerError, ProposalError) as exc:
                outcome = CachedOutcome(None, str(exc))
            except Exception as exc:  # a provider bug must not take the planner down
                outcome = CachedOutcome(None, f"provider failed: {type(exc).__name__}: {exc}")
            finally:
                self.seconds += time.monotonic() - t0
            self._cache[key] = outcome
        if outcome.error is not None:
            raise ReasonerError(outcome.error)
        assert outcome.reply is not None
        return outcome.reply

    def stats(self) -> dict[str, float | int | str]:
        return {"provider": self.name, "calls": self.calls, "cache_hits": self.cache_hits,
                "seconds": round(self.seconds, 3)}
