"""`thinkbot serve`: the planning service under uvicorn (see agent/cli.py)."""

from __future__ import annotations

import os

import typer


def register(app: typer.Typer) -> None:
    """Adds `serve` to ``app``."""

    @app.command()
    def serve(
        host: str = typer.Option("127.0.0.1", help="Interface to bind (0.0.0.0 in a container)."),
        port: int = typer.Option(8000, min=1, max=65535, help="TCP port."),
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
        try:
            settings = Settings()
        except ValidationError as exc:
            typer.echo(f"invalid THINKBOT_* settings:\n{exc}", err=True)
            raise typer.Exit(2) from exc
        for name in unknown_variables(os.environ):
            typer.echo(f"warning: {name} is not a ThinkBot setting (a typo?); ignored", err=True)
        uvicorn.run(create_app(settings), host=host, port=port, log_level=log_level)
