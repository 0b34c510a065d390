"""The ``thinkbot`` command: the one place that wires every package together.

``app`` builds the typer application from one module per command group (``serve``, ``llm``,
``sim``, ``alfred``, ``completer``, ``localizer``, ``evaluate``, ``view``); ``demo`` and
``service_runner`` start the planning service in process or on loopback for ``thinkbot demo``
and ``thinkbot eval``. This package may import any other; no package imports it (the import
tests enforce both), so the service, the models and the agent stay usable without it.
"""
