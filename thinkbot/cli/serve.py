"""`thinkbot serve`: the planning service under uvicorn (see thinkbot/cli/app.py).

Replicas: ``--workers N`` runs N uvicorn worker processes on one listening socket, which the
kernel spreads connections over; uvicorn's supervisor restarts a worker that dies. We chose
this over Ray Serve because the service is stateless (every request carries what it needs):
one address per machine needs no proxy, no new dependency and no cluster, the container
scales the same way (``--workers`` = cores), and across machines any load balancer in front
of several such processes does the rest. A replica that dies takes only its in-flight
requests with it, and both routes are pure, so the client's retries (on by default) resend
them to a live one.
"""

from __future__ import annotations

import gc
import os

import typer

# uvicorn imports the app in each worker process from this factory, so every worker
# builds its own models (nothing is shared between processes) from the same THINKBOT_*.
APP_FACTORY = "thinkbot.service.app:create_app"
THREADS_VARIABLE = "THINKBOT_LOCALIZER__THREADS"
LOAD_VARIABLE = "THINKBOT_LOAD_BEFORE_SERVING"


def worker_threads(cores: int, workers: int) -> int:
    """torch threads per worker that keep N workers from oversubscribing the cores."""
    return max(1, cores // max(1, workers))


def register(app: typer.Typer) -> None:
    """Adds `serve` to ``app``."""

    @app.command()
    def serve(
        host: str = typer.Option("127.0.0.1", help="Interface to bind (0.0.0.0 in a container)."),
        port: int = typer.Option(8000, min=1, max=65535, help="TCP port."),
        workers: int = typer.Option(
            1,
            min=1,
            max=64,
            help="Replicas: worker processes behind this one address (each loads the models).",
        ),
        log_level: str = typer.Option("info", help="uvicorn log level."),
    ) -> None:
        """Serve POST /complete and /localize; configuration comes from THINKBOT_* variables."""
        # Heavy imports here, so `thinkbot --help` works with the client-only install.
        try:
            import uvicorn
            from pydantic import ValidationError

            from thinkbot.service import Settings, create_app
            from thinkbot.service.settings import unknown_variables
        except ImportError as exc:
            typer.echo(
                f"`thinkbot serve` needs the service extra: pip install 'thinkbot[service]' "
                f"({exc})",
                err=True,
            )
            raise typer.Exit(2) from exc
        if workers > 1 and os.environ.get(THREADS_VARIABLE, "").strip() in ("", "0"):
            # Inherited by the workers' Settings(); an explicit value always wins.
            os.environ[THREADS_VARIABLE] = str(worker_threads(os.cpu_count() or 1, workers))
        if workers > 1:
            # The socket is shared: a replica that answered 503 not-ready while it (re)loads
            # would take its share of requests, and the kernel cannot route around it.
            os.environ.setdefault(LOAD_VARIABLE, "true")
        try:
            settings = Settings()  # validated once here, before any worker starts
        except ValidationError as exc:
            typer.echo(f"invalid THINKBOT_* settings:\n{exc}", err=True)
            raise typer.Exit(2) from exc
        for name in unknown_variables(os.environ):
            typer.echo(f"warning: {name} is not a ThinkBot setting (a typo?); ignored", err=True)
        if workers == 1:
            app = create_app(settings)
            # Everything imported so far (torch, FastAPI: some 210,000 objects) lives as long
            # as the server; frozen, the collector's full passes no longer walk it. Measured
            # here: one full pass 22-126 ms with it, time every request in flight waits
            # (issue 14's p99; the parent now builds each localize answer itself).
            gc.freeze()
            uvicorn.run(app, host=host, port=port, log_level=log_level)
            return
        uvicorn.run(
            APP_FACTORY, factory=True, workers=workers, host=host, port=port, log_level=log_level
        )
