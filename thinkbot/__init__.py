"""ThinkBot: a planning service for embodied agents that follow sparse human instructions.

Subpackages: ``client`` (wire contract + HTTP client), ``service`` (FastAPI app),
``models`` (instruction completer, object localizer), ``sim`` (GridHome), ``agent``
(episode loop, evaluation), ``alfred`` (ALFRED's reader, importer, priors), ``lab``
(training and benchmarks), ``cli`` (the ``thinkbot`` command, which wires them together);
the map of who imports whom is in the README and ``tests/test_package_imports.py``.
"""

__version__ = "0.1.0"
