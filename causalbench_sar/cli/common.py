"""What the command modules share: the command list's format (``_Group``), the console, the
options many commands take, tables and JSON output, spec parsing and default run folders."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated, Any, Optional

import numpy as np
import pandas as pd
import typer
from rich.console import Console
from rich.table import Table

from .. import universes
from ..errors import InputError
from ..params import parse_pairs, parse_spec, split_specs

class _Group(typer.core.TyperGroup):
    """A command group whose list gives each command's first sentence in full (wrapped, never cut)."""

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        """Write the Commands section."""
        rows = [(name, cmd.get_short_help_str(limit=10_000)) for name in self.list_commands(ctx)
                if (cmd := self.get_command(ctx, name)) is not None and not cmd.hidden]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


out = Console(soft_wrap=True)  # long lines (paths, reasons) are never wrapped or cut
BACKEND_HELP = "local (joblib processes), dask (a Dask cluster) or serial."
# Options that many commands share, declared once.
AsJson = Annotated[bool, typer.Option("--json", help="Print JSON.")]
Seed = Annotated[int, typer.Option("--seed", min=0, help="Root seed.")]
Jobs = Annotated[Optional[int], typer.Option("--jobs", "-j", help="Parallel workers (default: every core).")]
Backend = Annotated[str, typer.Option("--backend", help=BACKEND_HELP)]
Scheduler = Annotated[Optional[str], typer.Option("--scheduler", help="Dask scheduler address.")]
RunDir = Annotated[Optional[Path], typer.Option("--run-dir", help="Where results go (resumes).")]
Force = Annotated[bool, typer.Option("--force", help="When RUN_DIR's results.sqlite is empty or unreadable, "
                                     "set it aside (renamed .corrupt-TIME) and start over.")]
Standardize = Annotated[bool, typer.Option("--standardize", help="Every learner fits each dataset standardised "
                                           "(columns centred, unit variance); default: raw data.")]
FitTimeout = Annotated[Optional[float], typer.Option("--fit-timeout", help="Seconds each fit may take; a fit past "
                                                     "it is a failed cell (timed out) and the sweep goes on. "
                                                     "Default: no limit.")]
LEARNER_HELP = ("each a learner name (see learners list), ./FILE.py:CLASS, MODULE:CLASS or ./FILE.toml (an external "
                "command), with optional :k=v,...")


def _emit(obj: Any) -> None:
    """Print JSON to stdout (every command's ``--json``): strict JSON (RFC 8259), a non-finite
    number (NaN, an infinite bound) and a missing value printed as ``null``, any other object
    that JSON lacks as its text."""
    sys.stdout.write(json.dumps(_finite(obj), indent=2, default=str, allow_nan=False) + "\n")


def _finite(x: Any) -> Any:
    """``x`` with numpy values made Python ones and NaN, +-inf and pandas' NA made None, in every
    nested dict, list and tuple (``json.dumps`` writes those as NaN and Infinity, which no strict
    JSON reader accepts)."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_finite(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if x is pd.NA or (isinstance(x, float) and not math.isfinite(x)):
        return None
    return x


def _table(*headers: str) -> Table:
    """A rich table whose cells are never cut short: on a terminal too narrow for it, a long name
    or path folds onto the next line rather than ending in an ellipsis (see ``_print_table``)."""
    table = Table()
    for header in headers:
        table.add_column(header, overflow="fold")
    return table


def _print_table(table: Table) -> None:
    """Print a table: on a terminal within its width (folding, never cutting, long cells); off a
    terminal (a pipe, a file, a log) at its natural width, so that every name and path stays on
    one line, whole."""
    if out.is_terminal:
        out.print(table)
        return
    from rich.measure import Measurement

    natural = Measurement.get(out, out.options.update_width(100_000), table).maximum
    Console(file=out.file, width=max(natural, out.width)).print(table)


def _add_row(table: Table, values: Any) -> None:
    """Add a row of values as plain text (``_shown``): names, paths and messages are never read as
    rich markup."""
    from rich.text import Text

    table.add_row(*(Text(_shown(v)) for v in values))


def _shown(value: Any) -> str:
    """A table cell: integers without ".0", missing values (None, NaN, NA) as "-"."""
    if value is None or value is pd.NA or (isinstance(value, float) and np.isnan(value)):
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return f"{value:.3g}"
    return str(value)


def _universe_specs(text: str) -> list[tuple[str, dict[str, Any]]]:
    """Universe specs from ``--universe U[,U...]``, a universe file's name made absolute."""
    return [(universes.absolute_spec(name), params) for name, params in _specs(text, "--universe")]


def _specs(text: str, flag: str) -> list[tuple[str, dict[str, Any]]]:
    return [parse_spec(s) for s in split_specs(text)] or [parse_spec(text)]


def _learner_specs(text: str, param: list[str] = ()) -> list[tuple[str, dict[str, Any]]]:
    """Learner specs from ``--learner A[:k=v],B`` (any form ``learners.parse_specs`` reads: bank
    names, plug-in files, modules, entry points, external commands) and ``--param A.k=v`` flags."""
    from .. import learners

    specs = learners.parse_specs(text)
    by_name = {name: params for name, params in specs}
    for item in param:
        head, sep, rest = item.partition(".")
        if not sep or head not in by_name:
            raise InputError(f"--param {item}: expected LEARNER.key=value with LEARNER one of {list(by_name)}")
        by_name[head].update(parse_pairs(rest, f"--param {head}"))
    return specs


def _run_dir(run_dir: Optional[Path], kind: str) -> Path:
    if run_dir is not None:
        return run_dir
    import datetime as dt

    return Path("runs") / f"{kind}-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
