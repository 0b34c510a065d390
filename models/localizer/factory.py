"""Builds the localizer the service holds for its lifetime."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from thinkbot.client.schema import LocalizeRequest, LocalizeResponse, LocalizerModel
from thinkbot.models.localizer.base import Localizer, LocalizerConfig
from thinkbot.models.localizer.baselines import BaselineLocalizer, ColocationPrior
from thinkbot.models.localizer.common import LocalizerError, ModelUnavailableError

PACKAGE_DIR = Path(__file__).resolve().parent
SHIPPED_WEIGHTS = PACKAGE_DIR / "weights"
NETWORK_MODELS = (LocalizerModel.FULL, LocalizerModel.NO_GRAPH)


def default_priors_path() -> Path:
    """../shared/alfred/priors/prompter_mlmscore_gpt.csv beside the repository root."""
    repo_root = PACKAGE_DIR.parent.parent
    return repo_root.parent / "shared" / "alfred" / "priors" / "prompter_mlmscore_gpt.csv"


class ThinkBotLocalizer:
    """Dispatches each request to the model it asks for (the configured default otherwise).

    The networks (full, no-graph) share one text encoder and are loaded at build time; the
    co-location prior is read at build time too, and when it is missing only requests for
    ``colocation`` fail (``PriorsUnavailableError``), the rest keep working.
    """

    def __init__(self, config: LocalizerConfig) -> None:
        self.config = config
        if config.threads:
            import torch

            torch.set_num_threads(config.threads)
        if config.keep_freed_memory:  # process-wide, like the thread count above
            from thinkbot.models.localizer.malloc import keep_freed_memory

            keep_freed_memory()
        weights = Path(config.weights_dir) if config.weights_dir else SHIPPED_WEIGHTS
        self._networks: dict[str, Localizer] = {}
        self._missing: dict[str, str] = {}
        found = [m for m in NETWORK_MODELS if (weights / m.value / "config.json").is_file()]
        for m in NETWORK_MODELS:
            if m not in found:
                self._missing[m.value] = f"no trained weights for {m.value!r} under {weights}"
        if found:
            from thinkbot.models.localizer.inference import NetworkLocalizer
            from thinkbot.models.localizer.network import load_model
            from thinkbot.models.localizer.text import TextEncoder

            encoder = TextEncoder()
            for m in found:
                model = load_model(weights / m.value)
                model.config.name = m.value
                self._networks[m.value] = NetworkLocalizer(
                    model,
                    encoder,
                    config.max_batch,
                    config.batch_wait_ms,
                    batch_invariant=config.batch_invariant,
                )
        if config.default_model.value in self._missing:
            raise ModelUnavailableError(
                f"default_model {config.default_model.value!r}: "
                f"{self._missing[config.default_model.value]}"
            )
        prior: ColocationPrior | None = None
        self._prior_error: LocalizerError | None = None
        try:
            prior = ColocationPrior(config.priors_path or default_priors_path())
        except LocalizerError as exc:
            self._prior_error = exc
        self._baselines: dict[str, BaselineLocalizer] = {
            name: BaselineLocalizer(name, prior)
            for name in ("random", "frontier", "colocation", "observed-mask")
        }

    @property
    def networks(self) -> dict[str, Localizer]:
        """The loaded networks by model name (``NetworkLocalizer``s)."""
        return dict(self._networks)

    def model_for(self, name: LocalizerModel | None) -> Localizer:
        """The localizer answering ``name`` (the default when None)."""
        key = (name or self.config.default_model).value
        if key in self._networks:
            return self._networks[key]
        if key in self._missing:
            raise ModelUnavailableError(self._missing[key])
        if key == "colocation" and self._prior_error is not None:
            raise self._prior_error
        return self._baselines[key]

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        return self.model_for(request.options.model).localize(request, grid)

    def localize_many(
        self, requests: list[LocalizeRequest], grids: list[np.ndarray]
    ) -> list[LocalizeResponse | Exception]:
        """Several requests at once (the service's localizer child takes every request
        waiting): a network's share in one ``localize_many`` (stacked, each answer the one it
        gets alone), a baseline's one by one; each request's answer or its exception."""
        out: list[LocalizeResponse | Exception | None] = [None] * len(requests)
        shares: dict[int, tuple[Localizer, list[int]]] = {}
        for i, request in enumerate(requests):
            try:
                model = self.model_for(request.options.model)
            except LocalizerError as exc:
                out[i] = exc
                continue
            shares.setdefault(id(model), (model, []))[1].append(i)
        for model, idx in shares.values():
            many = getattr(model, "localize_many", None)
            if many is not None:
                answers = many([requests[i] for i in idx], [grids[i] for i in idx])
                for i, answer in zip(idx, answers, strict=True):
                    out[i] = answer
                continue
            for i in idx:
                try:
                    out[i] = model.localize(requests[i], grids[i])
                except Exception as exc:  # this request's own failure
                    out[i] = exc
        answers = [a for a in out if a is not None]
        if len(answers) != len(requests):  # a bug here, not the caller's fault
            raise RuntimeError(f"{len(requests) - len(answers)} requests got no answer")
        return answers

    def close(self) -> None:
        for net in self._networks.values():
            net.close()


def build_localizer(config: LocalizerConfig) -> Localizer:
    """The localizer for ``config``: every model of ``LocalizerModel`` behind one object.

    Raises ``ModelUnavailableError`` when the default model's weights are not installed.
    """
    return ThinkBotLocalizer(config)
