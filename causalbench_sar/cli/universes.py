"""The universe commands: ``universes list``, ``universes show``, ``universes validate``,
``universes import`` (a dataset universe file for a data file and its truth) and ``generate``
(a seeded dataset from a universe)."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Optional

import numpy as np
import typer
from rich.markup import escape

from .. import data, universes
from .common import AsJson, Seed, _emit, _Group, _print_table, _table, out

universes_app = typer.Typer(no_args_is_help=True, cls=_Group, help="The universe registry.")


def _universe_summary(u: universes.Universe) -> dict[str, Any]:
    """What ``universes show`` prints: ``true_edges`` is None for data without a truth, and
    ``rows`` the row count of real data (None for a simulated universe)."""
    names = u.observed
    edges = [[names[i], names[j]] for i, j in zip(*np.nonzero(u.true_adjacency()))] if u.has_truth else None
    return {
        "name": u.name,
        "description": u.description,
        "figure": u.figure,
        "params": u.params,
        "variables": [{"name": v.name, "kind": v.kind, "levels": v.levels, "hidden": v.hidden,
                       "mechanism": None if v.mechanism is None else
                       {"kind": v.mechanism.kind, "parents": v.mechanism.parents, "flip": v.mechanism.flip}}
                      for v in u.variables],
        "true_edges": edges,
        "rows": None if u.table is None else len(u.table),
    }


@universes_app.command("list")
def universes_list(as_json: AsJson = False) -> None:
    """List every universe: its observed nodes, true edges, kind (discrete, Gaussian, continuous
    or mixed), figure, parameters, source and description."""
    rows = []
    for name in universes.names():
        u = universes.get(name)
        rows.append({"name": name, "nodes": len(u.observed), "edges": int(u.true_adjacency().sum()),
                     "kind": u.data_kind, "figure": u.figure, "params": u.params, "source": u.reference,
                     "description": u.description})
    if as_json:
        _emit(rows)
        return
    table = _table("name", "nodes", "edges", "kind", "figure", "params", "source", "description")
    for r in rows:
        params = ",".join(f"{k}={v}" for k, v in r["params"].items())
        table.add_row(r["name"], str(r["nodes"]), str(r["edges"]), r["kind"], r["figure"] or "",
                      escape(params), escape(r["source"]), escape(r["description"]))
    _print_table(table)


@universes_app.command("show")
def universes_show(spec: str = typer.Argument(..., help="NAME[:key=value,...], or a universe file FILE.toml[:key=value,...]."),
                   as_json: AsJson = False) -> None:
    """Show a universe's variables, mechanisms and true edges."""
    summary = _universe_summary(universes.from_spec(spec))
    if as_json:
        _emit(summary)
        return
    out.print(f"[bold]{escape(summary['name'])}[/bold]  {escape(summary['description'])}")
    table = _table("variable", "kind", "levels", "hidden", "mechanism")
    for v in summary["variables"]:
        m = v["mechanism"]
        mech = ("data column" if summary["rows"] is not None else "root") if m is None else \
            f"{m['kind']}({', '.join(m['parents'])})" + (f" flip={m['flip']}" if m["flip"] else "")
        table.add_row(escape(v["name"]), v["kind"], str(v["levels"] or ""), "yes" if v["hidden"] else "", escape(mech))
    _print_table(table)
    if summary["rows"] is not None:
        out.print(f"rows: {summary['rows']} (a sample of n draws n distinct rows)", markup=False)
    if summary["true_edges"] is None:
        out.print("true edges: no truth given (curve stores graphs and edge frequencies, no scores)", markup=False)
    else:
        out.print("true edges: " + (", ".join(f"{a} -> {b}" for a, b in summary["true_edges"]) or "none"),
                  markup=False)


@universes_app.command("validate")
def universes_validate(path: Path = typer.Argument(..., help="A universe TOML file.")) -> None:
    """Check a universe file and draw a few rows from it; errors name the file and the field."""
    u = universes.validate_file(path)
    truth = f"{int(u.true_adjacency().sum())} true edges" if u.has_truth else "no truth"
    rows = f", {len(u.table)} rows" if u.table is not None else ""
    out.print(f"{path}: ok ({u.name}, {len(u.variables)} variables{rows}, {truth})", markup=False)


@universes_app.command("import")
def universes_import(
        data_file: Path = typer.Argument(..., help="The data: a .csv (with a header) or .parquet file."),
        out_path: Path = typer.Option(..., "--out", help="The universe file to write (.toml); never overwritten."),
        truth: Optional[Path] = typer.Option(None, "--truth", help="The true graph: an adjacency CSV with a header "
                                             "(rows causes), an edge list CSV (from,to), GML, DOT or BIF. "
                                             "Without it: no truth."),
        name: str = typer.Option("", "--name", help="The universe's name (default: the --out file's stem)."),
        description: str = typer.Option("", "--description", help="One line on the data."),
        discrete: str = typer.Option("", "--discrete", help="COL[,COL...]: discrete columns; their levels are "
                                     "read from the data. Every other column is continuous."),
        data_format: str = typer.Option("", "--data-format", help="csv or parquet (default: by suffix)."),
        truth_format: str = typer.Option("", "--truth-format", help="adjacency, edges, gml, dot or bif "
                                         "(default: by extension)."),
        ) -> None:
    """Write a universe file for a data file and its truth (paths relative to it), then validate it."""
    from .. import datasets

    written = datasets.write_universe(out_path, data_file, truth, name=name, description=description,
                                      data_format=data_format, truth_format=truth_format,
                                      discrete=[c.strip() for c in discrete.split(",") if c.strip()])
    universes_validate(written)


def generate(spec: str = typer.Argument(..., help="NAME[:key=value,...], or a universe file FILE.toml[:key=value,...]."),
             samples: int = typer.Option(..., "--samples", "-n", min=1, help="Number of rows."),
             seed: Seed = 0,
             do: Optional[str] = typer.Option(None, "--do", help="Intervention VAR=VALUE[,VAR=VALUE]."),
             out_path: Optional[Path] = typer.Option(None, "--out", help="Write .csv or .parquet here."),
             ) -> None:
    """Draw a seeded dataset from a universe (to stdout as CSV, or to --out)."""
    u = universes.from_spec(spec)
    interventions = universes.parse_do(do) if do else None
    u.check_samples(samples, "--samples")
    df = u.sample(samples, data.cell_seed(seed, *universes.stream_keys(u.name, u.params), samples, 0), do=interventions)
    if out_path is None:
        df.to_csv(sys.stdout, index=False)
    else:
        data.write_table(df, out_path)
        out.print(f"wrote {len(df)} rows x {df.shape[1]} columns to {out_path}", markup=False)


@universes_app.command("sortability")
def universes_sortability(spec: str = typer.Argument(..., help="NAME[:key=value,...], or a universe file FILE.toml[:key=value,...]."),
                          samples: str = typer.Option("100,1000", "--samples", "-n", help="Sizes n: a:b, a:b:step or a,b,c."),
                          graphs: int = typer.Option(20, "--graphs", help="Random graphs (graph_seed 0..G-1; dataset "
                                                     "replicates where the universe has no graph_seed)."),
                          seed: Seed = 0,
                          standardize: bool = typer.Option(False, "--standardize", help="Measure the data with unit "
                                                           "variances (var-sortability is then undefined)."),
                          as_json: AsJson = False) -> None:
    """Measure a universe's var- and R^2-sortability per n over random graphs, with 95% t intervals."""
    from .. import sortability
    from ..params import parse_spec
    from ..sweep import parse_range

    name, params = parse_spec(spec)
    table_ = sortability.summary(sortability.over_graphs(name, params, parse_range(samples), graphs, seed=seed,
                                                         standardize=standardize))
    if as_json:
        _emit(table_.to_dict(orient="records"))
        return
    table = _table("n", "score", "mean", "95% CI over graphs", "graphs", "includes 0.5")
    for r in table_.itertuples(index=False):
        table.add_row(str(r.n), r.score, f"{r.mean:.3f}", f"[{r.ci_low:.3f}, {r.ci_high:.3f}]", str(r.graphs),
                      "yes" if r.covers_half else "no")
    _print_table(table)
