"""The stored-runs command: ``runs list``."""
from __future__ import annotations

from pathlib import Path

import typer

from .common import AsJson, _add_row, _emit, _Group, _print_table, _table

runs_app = typer.Typer(no_args_is_help=True, cls=_Group, help="Stored runs.")


@runs_app.command("list")
def runs_list(root: Path = typer.Option(Path("runs"), "--root", help="Where to look for runs."),
              as_json: AsJson = False) -> None:
    """List the runs under a folder: kind, universes, learners, cells stored and expected."""
    from .. import listing

    df = listing.list_runs(root)
    if as_json:
        _emit(df.astype(object).where(df.notna(), None).to_dict(orient="records"))
        return
    table = _table(*df.columns)
    for row in df.itertuples(index=False):
        _add_row(table, row)
    _print_table(table)
