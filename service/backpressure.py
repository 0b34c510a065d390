"""Backpressure: a bounded queue in front of a model that says "busy" at once.

A robot's planner would rather hear "overloaded, retry in a second" now than get an answer
half a second late, so each model sits behind an ``AdmissionGate``. The gate counts the
requests it let in and not yet finished, and measures how fast they drain: the time between
answers while it is busy, over the last ``window`` answers (with batching, a batch answers
many at once, so this is the per-request cost at the current load, not one forward's). A
new request is let in only when the wait it would have behind the ones in flight,
``(in_flight + 1) x seconds per answer``, stays within ``max_wait_ms`` and the queue is under
``max_queue``; otherwise it is refused before any model work, with 503 ``overloaded``,
``Retry-After`` (whole seconds, as HTTP defines it) and the finer ``Retry-After-Ms`` header and
``retry_after_ms`` body field. Until the first answer the gate knows no cost and admits up to
the queue.

The millisecond hint is a schedule, not only an estimate (issue 14): the first request shed
in a burst is told to come back when the queue ahead will have drained to the bound, the next
one a service time later, and so on, so clients that honour the hint return about as fast as
answers free places instead of all at once (a whole-second ``Retry-After`` made them idle
for a second and then arrive together; no hint made them retry at once, a storm of 503s that
took the event loop from the admitted requests). The schedule's lead over now is capped at
``max_queue`` service times: a client that ignores the hint (``hey``) would otherwise push
it without bound.

Everything runs on the event loop thread (admit/release are called from async routes with no
await in between), so the counters need no lock.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from thinkbot.service.errors import Overloaded

__all__ = ["AdmissionGate", "Ticket"]


@dataclass
class Ticket:
    """One admitted request: when it was let in."""

    admitted_at: float


class AdmissionGate:
    """Admits while the predicted queue wait is within ``max_wait_ms`` (see the module doc).

    ``min_in_flight`` requests are always admitted (a lone request is never shed, whatever
    the estimate says); ``max_wait_ms`` = 0 turns shedding off except for ``max_queue``.
    """

    def __init__(
        self,
        name: str,
        max_wait_ms: float,
        max_queue: int,
        min_in_flight: int = 1,
        clock: Callable[[], float] = time.perf_counter,
        on_shed: Callable[[], None] | None = None,
        window: int = 32,
    ) -> None:
        if max_queue < 1 or min_in_flight < 1:
            raise ValueError("max_queue and min_in_flight must be >= 1")
        self.name = name
        self.max_wait_s = max_wait_ms / 1000.0
        self.max_queue = max_queue
        self.min_in_flight = min_in_flight
        self._clock = clock
        self.in_flight = 0
        # Answer times of the current busy period (the oldest is its start), last ``window``.
        self._answers: deque[float] = deque(maxlen=window + 1)
        self.seconds_per_answer: float | None = None  # unknown until the first answer
        self.shed = 0  # refused so far
        self._on_shed = on_shed  # the service's metrics counter
        # The latest time a shed request was told to come back at (see the module doc).
        self._hinted_until = 0.0

    def predicted_wait_s(self) -> float:
        """What a request let in now would wait, by the current estimate."""
        return (self.in_flight + 1) * (self.seconds_per_answer or 0.0)

    def retry_after_s(self, now: float) -> float:
        """When a request refused now should come back, in seconds from now (the next free
        place in the schedule of the module doc), and books that place."""
        if self.seconds_per_answer is None:
            return 1.0  # no answer yet to pace by (the queue bound refused it): a second
        per = self.seconds_per_answer
        # Past the wait bound by ``excess``: the queue ahead drains that much in ``excess``.
        excess = max(self.predicted_wait_s() - self.max_wait_s if self.max_wait_s > 0 else 0.0,
                     (self.in_flight + 1 - self.max_queue) * per, per)  # fmt: skip
        at = max(now + excess, self._hinted_until)
        at = min(at, now + max(excess, self.max_queue * per))
        self._hinted_until = at + per
        return at - now

    def admit(self) -> Ticket:
        """A ticket, or ``Overloaded`` (503) with ``Retry-After`` (whole seconds) and
        ``Retry-After-Ms`` (the schedule's place, see the module doc)."""
        if self.in_flight >= self.min_in_flight:
            wait = self.predicted_wait_s()
            over_wait = self.max_wait_s > 0 and wait > self.max_wait_s
            if self.in_flight >= self.max_queue or over_wait:
                self.shed += 1
                if self._on_shed is not None:
                    self._on_shed()
                # Rounded first: float noise must not add a ms (30.000000001 is 30).
                hint_ms = max(1, math.ceil(round(self.retry_after_s(self._clock()) * 1000.0, 3)))
                # The header's unit is the second: at least one, for clients that read only it.
                retry_after = max(1, math.ceil(hint_ms / 1000.0))
                raise Overloaded(
                    f"the {self.name} queue is full: {self.in_flight} requests in flight, "
                    f"about {wait * 1000:.0f} ms of work (this server waits at most "
                    f"{self.max_wait_s * 1000:.0f} ms, queues at most {self.max_queue}); "
                    f"retry after {hint_ms} ms",
                    headers={"retry-after": str(retry_after), "retry-after-ms": str(hint_ms)},
                    retry_after_ms=hint_ms,
                )
        now = self._clock()
        if self.in_flight == 0:
            # A busy period starts: intervals measured across an idle gap would count the
            # idle time as work.
            self._answers.clear()
            self._answers.append(now)
        self.in_flight += 1
        return Ticket(admitted_at=now)

    @contextlib.contextmanager
    def admitted(self) -> Iterator[Ticket]:
        """``admit()`` for the block; released when it ends, as answered unless it raised."""
        ticket = self.admit()
        ok = False
        try:
            yield ticket
            ok = True
        finally:
            self.release(ticket, ok)

    def release(self, ticket: Ticket, ok: bool = True) -> None:
        """The request is done. An answered one updates the drain rate; a failed one (a fast
        4xx, say) says nothing about the model's cost and is only counted out."""
        self.in_flight -= 1
        if not ok:
            return
        self._answers.append(self._clock())
        answered = len(self._answers) - 1
        if answered >= 1:
            self.seconds_per_answer = (self._answers[-1] - self._answers[0]) / answered
