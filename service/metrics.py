"""Prometheus metrics on a registry owned by one app (never the process-global one), so
two apps in one process (tests, workers) never share or clash on series."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.exposition import CONTENT_TYPE_LATEST

__all__ = ["CONTENT_TYPE_LATEST", "Metrics"]

# From a 1 ms cache hit to a 30 s LLM deadline.
_LATENCY_BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5, 10, 30)


class Metrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter(
            "thinkbot_http_requests",
            "HTTP requests by route template, method and status.",
            ["route", "method", "status"],
            registry=self.registry,
        )
        self.latency = Histogram(
            "thinkbot_http_request_duration_seconds",
            "Time from request start to response end, by route template.",
            ["route"],
            buckets=_LATENCY_BUCKETS,
            registry=self.registry,
        )
        self.completer_responses = Counter(
            "thinkbot_completer_responses",
            "Completions by the backend that answered (the response's 'backend').",
            ["backend"],
            registry=self.registry,
        )
        self.completer_fallbacks = Counter(
            "thinkbot_completer_fallbacks",
            "Completions where the backend fell back (the response's 'fallback.used').",
            ["backend"],
            registry=self.registry,
        )
        self.localizer_responses = Counter(
            "thinkbot_localizer_responses",
            "Localizations by the model that answered (the response's 'model').",
            ["model"],
            registry=self.registry,
        )

        self.shed = Counter(
            "thinkbot_shed_requests",
            "Requests refused with 503 overloaded by a model's admission gate.",
            ["gate"],
            registry=self.registry,
        )

    def observe_request(self, route: str, method: str, status: int, seconds: float) -> None:
        self.requests.labels(route=route, method=method, status=str(status)).inc()
        self.latency.labels(route=route).observe(seconds)

    def render(self) -> bytes:
        return generate_latest(self.registry)
