"""The discovery commands: ``metrics``, ``curve``, ``scale``, ``report`` (of any run),
``reproduce discovery``, ``golden update`` and ``peers``."""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any, Optional

import pandas as pd
import typer

from .. import data, universes
from ..errors import InputError
from ..params import parse_spec
from .common import (LEARNER_HELP, AsJson, Backend, FitTimeout, Force, Jobs, RunDir, Scheduler, Seed, Standardize,
                     _add_row, _emit, _Group, _learner_specs, _print_table, _run_dir, _table, _universe_specs, out)

golden_app = typer.Typer(no_args_is_help=True, cls=_Group, help="Golden summary curves (result-quality regression).")


def metrics_cmd(truth: str = typer.Option(..., "--truth", help="The true universe, NAME[:k=v,...] or FILE.toml[:k=v,...]."),
                pred: Path = typer.Option(..., "--pred", help="CSV adjacency or weight matrix with a header."),
                threshold: float = typer.Option(0.0, "--threshold", min=0.0, help="Edges are |w| > threshold."),
                as_json: AsJson = False) -> None:
    """Score a predicted graph against a universe's true DAG."""
    from .. import metrics

    u = universes.from_spec(truth)
    est = data.read_matrix(pred, u.observed, threshold=threshold)
    scores = metrics.evaluate(u.true_adjacency(), est, threshold=threshold)
    if as_json:
        _emit(scores)
        return
    table = _table("metric", "value", "better")
    for name in metrics.METRICS:
        table.add_row(name, f"{scores[name]:.4g}", metrics.BETTER[name])
    _print_table(table)


def curve(universe: str = typer.Option(..., "--universe", "-u", help="U[,U...], each NAME[:k=v,...] or a universe "
                                       "file FILE.toml[:k=v,...]."),
          learner: str = typer.Option(..., "--learner", "-l", help="L[,L...], " + LEARNER_HELP + "."),
          samples: str = typer.Option("1:30", "--samples", help="a:b, a:b:step or a,b,c."),
          datasets: int = typer.Option(10, "--datasets", help="Dataset replicates per n."),
          restarts: int = typer.Option(1, "--restarts", help="Fits per dataset (random inits or bootstrap)."),
          bootstrap: bool = typer.Option(False, "--bootstrap", help="Restarts fit row resamples."),
          sortnregress: bool = typer.Option(False, "--sortnregress", help="Add the sortnregress artefact check."),
          standardize: Standardize = False,
          seed: Seed = 0,
          jobs: Jobs = None,
          backend: Backend = "local",
          scheduler: Scheduler = None,
          run_dir: RunDir = None,
          param: list[str] = typer.Option([], "--param", "-p", help="LEARNER.key=value; repeatable."),
          report: bool = typer.Option(True, "--report/--no-report", help="Write the HTML report at the end "
                                      "(into RUN_DIR/report)."),
          force: Force = False,
          fit_timeout: FitTimeout = None,
          ) -> None:
    """SHD, precision and every metric against sample size: one row per fit, resumable."""
    from .. import sweep

    spec = sweep.SweepSpec(universes=_universe_specs(universe), learners=_learner_specs(learner, param),
                           samples=sweep.parse_range(samples), datasets=datasets, restarts=restarts, seed=seed,
                           bootstrap=bootstrap, sortnregress=sortnregress, standardize=standardize)
    where = _run_dir(run_dir, "curve")
    rows = sweep.run(spec, where, backend=backend, jobs=jobs, scheduler=scheduler, command=sys.argv, force=force,
                     fit_timeout=fit_timeout)
    _stored(rows, where)
    if report:
        _report(where, None)


def _stored(rows: pd.DataFrame, where: Path, quiet: bool = False) -> None:
    """Print what a sweep's store holds (fits stored, failed, why and at which n; not when
    ``quiet``); when every fit failed, say so on stderr and exit 1, before any report is written."""
    from .. import curves

    if not quiet:
        out.print(curves.outcome(rows, where), markup=False, highlight=False)
    failed = rows["error"].fillna("") != ""
    if len(rows) and failed.all():
        sys.stderr.write(f"causalbench: error: every one of the {len(rows)} fits in {where} failed; "
                         "no report written\n")
        raise SystemExit(1)


def scale(universe: str = typer.Option("paper-scaling", "--universe", "-u", help="A family, NAME[:k=v,...] or FILE.toml[:k=v,...]."),
          param: str = typer.Option("nodes=2:9", "--param", help="The varied parameter, KEY=a:b or KEY=a,b,c."),
          target: str = typer.Option("paper_precision>=0.75", "--target", help="METRIC>=VALUE (or <=, >, <)."),
          learner: str = typer.Option("notears-lasso:w_threshold=0.8,beta=0.01,max_iter=50", "--learner", "-l",
                                      help="L[,L...], " + LEARNER_HELP + "."),
          max_samples: int = typer.Option(30, "--max-samples", help="Largest n tried."),
          datasets: int = typer.Option(10, "--datasets", help="Dataset replicates per n."),
          standardize: Standardize = False,
          seed: Seed = 0,
          jobs: Jobs = None,
          backend: Backend = "local",
          scheduler: Scheduler = None,
          run_dir: RunDir = None,
          force: Force = False,
          fit_timeout: FitTimeout = None,
          as_json: AsJson = False,
          ) -> None:
    """Fig 8: for each value of a family parameter, the smallest n whose mean metric reaches a target."""
    from .. import curves, sweep

    name, fixed = parse_spec(universes.absolute_spec(universe))
    key, sep, values = param.partition("=")
    if not sep or not key.strip():
        raise InputError(f"--param {param}: expected KEY=a:b or KEY=a,b,c")
    where = _run_dir(run_dir, "scale")
    rows = sweep.run_scale(name, key.strip(), sweep.parse_range(values, f"--param {key}"), target, where,
                           learners_=_learner_specs(learner), max_samples=max_samples, universe_params=fixed,
                           datasets=datasets, seed=seed, standardize=standardize, backend=backend, jobs=jobs,
                           scheduler=scheduler, command=sys.argv, force=force, fit_timeout=fit_timeout)
    _stored(rows, where, quiet=as_json)
    result = curves.samples_to_target(rows, target, by=key.strip())
    if as_json:
        _emit(result.to_dict(orient="records"))
        return
    table = _table(*map(str, result.columns))
    for row in result.itertuples(index=False):
        _add_row(table, row)
    _print_table(table)


RL_KINDS = ("tie", "reproduce-rl")
DISCOVERY_KINDS = ("curve", "scale", "reproduce-discovery")
REPORT_MARK = ".causalbench-report"
"""The file a report folder gets, so that ``report --out`` may later write into it again."""


def _report_folder(target: Path, own: bool) -> None:
    """Refuse a report folder that would overwrite other files: ``--out`` must be missing, empty
    or a folder a report was written to before (it holds ``REPORT_MARK``); ``own`` is the run's
    own RUN_DIR/report, which only reports use."""
    flag = "report folder" if own else "--out"
    if target.exists() and not target.is_dir():
        raise InputError(f"{flag} {target}: is a file; expected a folder for the report")
    if own or not target.is_dir() or (target / REPORT_MARK).exists():
        return
    others = sorted(p.name for p in target.iterdir())
    if others:
        shown = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
        raise InputError(f"--out {target}: holds files that no report wrote ({shown}); give an empty or new "
                         "folder, or one a report was written to before")


def _check_discovery_run(run_dir: Path) -> None:
    """One line instead of a report when ``run_dir`` holds no discovery run to report: a store that is
    corrupt, a run of another kind (a single RL run), no cell stored, or only failed fits."""
    from .. import curves, runs

    for path in sorted(run_dir.glob(f"**/{runs.MANIFEST}")):
        try:
            kind = runs.read_manifest(path.parent).get("kind")
        except (InputError, AttributeError):
            continue  # a corrupt manifest is reported by the report itself, or by runs list
        if kind == "rl":
            raise InputError(f"{path.parent}: a single RL training run (kind 'rl'); report reads sweeps (curve, "
                             "scale, reproduce discovery), active runs and RL collections (tie, reproduce rl); "
                             "evaluate this "
                             f"run with: causalbench rl evaluate {path.parent}")
        if kind not in DISCOVERY_KINDS:
            raise InputError(f"{path.parent}: a run of kind {kind!r} among discovery runs; report reads an active, "
                             "tie or reproduce-rl run by itself, and curve, scale and reproduce-discovery runs "
                             "(also several below one folder)")
    stores = sorted(p.parent for p in run_dir.glob(f"**/{runs.RESULTS}"))
    if not stores:
        raise InputError(f"{run_dir}: no run found (no {runs.RESULTS} in it or below it)")
    rows = [runs.load(path) for path in stores]  # a corrupt store: one line, nothing reported
    total = sum(len(r) for r in rows)
    if total == 0:
        raise InputError(f"{run_dir}: no cell stored yet (0 fits); run or resume the sweep first, "
                         "so no report was written")
    failed = [r for r in rows if len(r) and (r["error"].fillna("") != "").all()]
    if sum(len(r) for r in failed) == total:
        raise InputError(f"{run_dir}: every one of the {total} stored fits failed, so no report was written "
                         f"({curves.outcome(pd.concat(rows, ignore_index=True), run_dir, show=1)})")


def _report(run_dir: Path, out_dir: Optional[Path], **kwargs: Any) -> Path:
    """Write a run's report (an RL collection's own, or the discovery report) into ``out_dir``,
    by default RUN_DIR/report, and print its path."""
    from .. import runs

    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: no such run directory")
    target = out_dir or run_dir / "report"
    _report_folder(target, own=out_dir is None)
    manifest = runs.read_manifest(run_dir) if (run_dir / runs.MANIFEST).exists() else {}
    if kwargs.get("diff") and manifest.get("kind") in (*RL_KINDS, "active"):
        raise InputError(f"--diff: {run_dir} is a run of kind {manifest['kind']}; only sweeps' reports (curve, scale, "
                         "reproduce discovery) draw learned graphs")
    if manifest.get("kind") in RL_KINDS:
        from ..report import tie as tie_report

        index = tie_report.write_report(run_dir, target)
    elif manifest.get("kind") == "active":
        from ..report import active as active_report

        runs.check_store(run_dir, "no report was written")
        index = active_report.write_report(run_dir, target)
    else:
        from .. import report

        _check_discovery_run(run_dir)
        index = report.write_report(run_dir, target, **kwargs)
    (target / REPORT_MARK).write_text(json.dumps({"run_dir": str(run_dir), "written": runs.now()}) + "\n")
    out.print(f"report: {index}", markup=False, highlight=False)
    return index


MinDatasets = Annotated[Optional[int], typer.Option(
    "--min-datasets", help="Fewest fitted datasets a point needs to count for first n and stable n "
                           "(drawn filled); default: all of them.")]


def report_cmd(run_dir: Path = typer.Argument(..., help="A run directory."),
               out_dir: Optional[Path] = typer.Option(None, "--out", help="Report folder: new, empty, or one a "
                                                      "report wrote before (default: RUN_DIR/report)."),
               min_datasets: MinDatasets = None,
               diff: list[str] = typer.Option([], "--diff", help="UNIVERSE:LEARNER:N[:REPLICATE] (replicate 0 by "
                                              "default): draw that fit's learned graph beside the truth; repeatable "
                                              "or comma-separated. Default: per universe, the learner with the "
                                              "lowest mean SHD at the largest n, replicate 0."),
               ) -> None:
    """Write index.html and PNG figures for a run."""
    _report(run_dir, out_dir, min_success=min_datasets, **({"diff": diff} if diff else {}))


def reproduce_discovery(run_dir: Path = typer.Option(Path("runs/reproduce-discovery"), "--run-dir",
                                                     help="Where results go (resumes)."),
                        out_dir: Optional[Path] = typer.Option(None, "--out", help="Report folder: new, empty, "
                                                               "or one a report wrote before (default: "
                                                               "RUN_DIR/report)."),
                        datasets: int = typer.Option(10, "--datasets", help="Dataset replicates per n."),
                        standardize: Standardize = False,
                        seed: Seed = 0,
                        jobs: Jobs = None,
                        backend: Backend = "local",
                        scheduler: Scheduler = None,
                        min_datasets: MinDatasets = None,
                        force: Force = False,
                        fit_timeout: FitTimeout = None,
                        ) -> None:
    """Figs 3-8: the paper's learner and metrics beside corrected metrics, modern learners and baselines;
    then the ER learner ranking at sortability near 0.5 (er-iscm) and raw (er-linear), beside sortnregress."""
    from .. import reproduce, runs

    if out_dir is not None:
        _report_folder(out_dir, own=False)  # before the sweeps, not after them
    where = reproduce.discovery(run_dir, datasets=datasets, seed=seed, standardize=standardize, backend=backend,
                                jobs=jobs, scheduler=scheduler, command=sys.argv, force=force, fit_timeout=fit_timeout)
    for part in ("curves", "scale", "er"):
        _stored(runs.load(where / part), where / part)
    _report(where, out_dir, title="Reproduction of the paper's causal discovery (Figs 3-8), and an ER ranking",
            min_success=min_datasets)


@golden_app.command("update")
def golden_update(csv: Optional[Path] = typer.Option(None, "--csv", help="Default: tests/golden/curves.csv."),
                  diff: Optional[Path] = typer.Option(None, "--diff", help="Where the review diff goes."),
                  ) -> None:
    """Recompute the golden curves on purpose and write a diff to review before committing."""
    from .. import golden

    path, diff_path, moved = golden.update(csv or golden.GOLDEN_CSV, diff)
    out.print(f"golden curves: {path}; diff to review: {diff_path}; {len(moved)} points moved beyond tolerance")


def peers(out_dir: Path = typer.Option(Path("runs/peers/report"), "--out", help="Report folder."),
          setting: list[str] = typer.Option(["paper", "er20"], "--setting", help="paper and/or er20; repeatable."),
          learner: Optional[str] = typer.Option(None, "--learner", "-l", help="More participants: L[,L...], "
                                                + LEARNER_HELP + "."),
          seed: Seed = 0,
          ) -> None:
    """Our learners, CausalNex, the NOTEARS reference and sortnregress on the same data: time and SHD."""
    from .. import peers as peers_

    extra = _learner_specs(learner) if learner else []
    out.print(f"report: {peers_.write(out_dir, settings=setting, seed=seed, learners_=extra)}")
