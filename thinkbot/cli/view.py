"""`thinkbot view DIR`: recorded episodes in the browser (on 127.0.0.1, or one HTML file)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    """Adds ``view`` to ``app``."""

    @app.command("view")
    def view_cmd(
        folder: Annotated[
            Path, typer.Argument(help="Traces written by `thinkbot eval --record` or `demo`.")
        ],
        html: Annotated[
            Path | None,
            typer.Option(help="Write one self-contained page here (opens offline) and exit."),
        ] = None,
        port: Annotated[int, typer.Option(min=0, max=65535, help="Port on 127.0.0.1.")] = 8765,
    ) -> None:
        """Shows recorded episodes: a table (failures first) and a step-by-step player."""
        from rich.console import Console

        from thinkbot.agent.viewer import write_html

        console = Console()
        try:
            if html is not None:
                out, loaded = write_html(folder, html)
                for why in loaded.skipped:
                    console.print(f"[yellow]skipped {why}[/]")
                console.print(f"{len(loaded.rows)} episodes in {out} (open it in a browser)")
                return
            from thinkbot.agent.viewer.server import make_server

            server = make_server(folder, "127.0.0.1", port)
        except FileNotFoundError as exc:
            raise typer.BadParameter(str(exc), param_hint="FOLDER") from None
        except OSError as exc:  # the port is taken
            raise typer.BadParameter(f"cannot listen on 127.0.0.1:{port}: {exc}") from None
        for why in server.loaded.skipped:
            console.print(f"[yellow]skipped {why}[/]")
        console.print(f"{len(server.loaded.rows)} episodes at {server.url} (Ctrl-C stops)")
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            pass
        finally:
            server.server_close()
