"""The ``causalbench`` command (typer + rich).

Bad usage and bad input print one line on stderr and exit with code 2, never a traceback.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Optional

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from . import data, universes
from .errors import InputError
from .params import parse_pairs, parse_spec

try:  # typer >= 0.20 carries its own copy of click
    from typer._click.exceptions import ClickException, NoArgsIsHelpError
except ImportError:  # pragma: no cover - older typer uses click itself
    from click.exceptions import ClickException, NoArgsIsHelpError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Benchmark causal discovery for search-and-rescue robots.")
universes_app = typer.Typer(no_args_is_help=True, help="The universe registry.")
learners_app = typer.Typer(no_args_is_help=True, help="The bank of structure learners.")
app.add_typer(universes_app, name="universes")
app.add_typer(learners_app, name="learners")
out = Console()


def _emit(obj: Any) -> None:
    """Print JSON to stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, default=_jsonable) + "\n")


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _universe_summary(u: universes.Universe) -> dict[str, Any]:
    names = u.observed
    adj = u.true_adjacency()
    return {
        "name": u.name,
        "description": u.description,
        "figure": u.figure,
        "params": u.params,
        "variables": [{"name": v.name, "kind": v.kind, "levels": v.levels, "hidden": v.hidden,
                       "mechanism": None if v.mechanism is None else
                       {"kind": v.mechanism.kind, "parents": v.mechanism.parents, "flip": v.mechanism.flip}}
                      for v in u.variables],
        "true_edges": [[names[i], names[j]] for i, j in zip(*np.nonzero(adj))],
    }


@universes_app.command("list")
def universes_list(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """List every universe with its description and parameters."""
    rows = []
    for name in universes.names():
        u = universes.get(name)
        rows.append({"name": name, "figure": u.figure, "params": u.params, "description": u.description})
    if as_json:
        _emit(rows)
        return
    table = Table("name", "figure", "params", "description")
    for r in rows:
        table.add_row(r["name"], r["figure"] or "", ",".join(f"{k}={v}" for k, v in r["params"].items()),
                      r["description"])
    out.print(table)


@universes_app.command("show")
def universes_show(spec: str = typer.Argument(..., help="NAME or NAME:key=value,..."),
                   as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Show a universe's variables, mechanisms and true edges."""
    summary = _universe_summary(universes.from_spec(spec))
    if as_json:
        _emit(summary)
        return
    out.print(f"[bold]{summary['name']}[/bold]  {summary['description']}")
    table = Table("variable", "kind", "levels", "hidden", "mechanism")
    for v in summary["variables"]:
        m = v["mechanism"]
        mech = "root" if m is None else f"{m['kind']}({', '.join(m['parents'])})" + (f" flip={m['flip']}" if m["flip"] else "")
        table.add_row(v["name"], v["kind"], str(v["levels"] or ""), "yes" if v["hidden"] else "", mech)
    out.print(table)
    out.print("true edges: " + (", ".join(f"{a} -> {b}" for a, b in summary["true_edges"]) or "none"))


@universes_app.command("validate")
def universes_validate(path: Path = typer.Argument(..., help="A universe TOML file.")) -> None:
    """Check a universe file; errors name the file and the field."""
    u = universes.load_file(path)
    out.print(f"{path}: ok ({u.name}, {len(u.variables)} variables, {int(u.true_adjacency().sum())} true edges)")


@app.command()
def generate(spec: str = typer.Argument(..., help="NAME or NAME:key=value,..."),
             samples: int = typer.Option(..., "--samples", "-n", min=1, help="Number of rows."),
             seed: int = typer.Option(0, "--seed", help="Root seed."),
             do: Optional[str] = typer.Option(None, "--do", help="Intervention VAR=VALUE[,VAR=VALUE]."),
             out_path: Optional[Path] = typer.Option(None, "--out", help="Write .csv or .parquet here."),
             ) -> None:
    """Draw a seeded dataset from a universe (to stdout as CSV, or to --out)."""
    u = universes.from_spec(spec)
    interventions = parse_pairs(do, "--do") if do else None
    df = u.sample(samples, data.cell_seed(seed, u.name, u.params, samples, 0), do=interventions)
    if out_path is None:
        df.to_csv(sys.stdout, index=False)
    else:
        data.write_table(df, out_path)
        out.print(f"wrote {len(df)} rows x {df.shape[1]} columns to {out_path}")


def main() -> None:
    """Entry point: run the app, turning usage and input errors into one line and exit code 2."""
    command = typer.main.get_command(app)
    try:
        command.main(args=sys.argv[1:], prog_name="causalbench", standalone_mode=False)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        sys.stderr.write("causalbench: aborted\n")
        sys.exit(130)
    except NoArgsIsHelpError as exc:
        sys.stdout.write(exc.format_message() + "\n")
        sys.exit(2)
    except ClickException as exc:
        message = " ".join(exc.format_message().split())
        sys.stderr.write(f"causalbench: error: {message}\n")
        sys.exit(2)
    except InputError as exc:
        sys.stderr.write(f"causalbench: error: {exc}\n")
        sys.exit(2)
