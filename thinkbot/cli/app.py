"""The ``thinkbot`` command. Each area registers its own commands from its own module.

Command modules import heavy dependencies inside the command bodies, so ``thinkbot --help``
stays fast and works with the client-only install.
"""

from __future__ import annotations

import typer

from thinkbot.cli import (
    alfred,
    completer,
    evaluate,
    llm,
    localizer,
    serve,
    sim,
    view,
)
from thinkbot.cli.output import quiet_third_party, widen_when_piped

app = typer.Typer(
    help="ThinkBot planning service, GridHome simulator and evaluation.", no_args_is_help=True
)
sim_app = typer.Typer(
    help="GridHome simulator: expert runs, ALFRED replay, rendering.", no_args_is_help=True
)
bench_app = typer.Typer(help="External benchmarks of the two modules.", no_args_is_help=True)
app.add_typer(sim_app, name="sim")


@app.callback()
def _global_options(
    verbose: bool = typer.Option(
        False, "--verbose", "-v", help="Also show third-party progress bars (model loading)."
    ),
) -> None:
    quiet_third_party(verbose=verbose)


app.add_typer(bench_app, name="bench")

serve.register(app)
llm.register(app)
sim.register(sim_app)
alfred.register(sim_app)
completer.register(bench_app)
localizer.register(app, bench_app)
evaluate.register(app)
view.register(app)


def main() -> None:
    widen_when_piped()
    app()
