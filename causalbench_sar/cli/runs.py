"""The stored-runs commands: ``runs list`` and ``runs export``."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import AsJson, _add_row, _emit, _Group, _print_table, _table, out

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


@runs_app.command("export")
def runs_export(run_dir: Path = typer.Argument(..., help="A run directory (or a folder of runs, such as a "
                                                "reproduction's)."),
                fmt: str = typer.Option("csv", "--format", help="csv, parquet or json."),
                out_file: Optional[Path] = typer.Option(None, "--out", help="The file to write (default: "
                                                        "RUN_DIR/export.FORMAT)."),
                graphs: bool = typer.Option(False, "--graphs", help="Add each fit's learned graph: edges, the JSON "
                                            "list [[cause, effect], ...] (a CPDAG's undirected edge in both "
                                            "directions), and nodes, the JSON list of the universe's observed "
                                            "variables (the adjacency's row and column order)."),
                ) -> None:
    """One row per stored fit with every key, seed, fit info, error and metric (orientation scores included).

    Every run kind: a sweep's rows are its fits; an RL, tie or active run's rows are exported as
    stored. The columns store (the store's folder) and store_kind come first. Missing values: NaN in CSV,
    null in JSON (pandas' table orient: a schema of the column types, then the records); parquet
    keeps the types. Read any of them back with causalbench_sar.export.read(FILE).
    """
    from .. import export

    path, df = export.write(run_dir, out_file, fmt=fmt, graphs=graphs)
    out.print(f"exported {len(df)} rows x {df.shape[1]} columns to {path}", markup=False, highlight=False)
