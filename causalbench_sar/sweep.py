"""Sweeps: fit every (universe, learner, n, replicate, restart) cell and store one row per fit.

Seeding. The dataset of a cell is ``u.sample(n, data.cell_seed(root, "data", universe,
universe_params, n, replicate))``: it depends on its own keys only, so it is the same for every
learner and restart, and it does not change when cells are added, removed or reordered.

Restarts. A restart ``r`` of a learner with a ``seed`` parameter that is not deterministic gets
its own seed, ``cell_seed(root, "learner", ..., replicate, r)``. A deterministic learner (or one
whose seed the user fixed) repeats the same fit on the same data, as the paper's 10 "trials"
did; the sweep says so in a note and runs restart 0 only. With ``bootstrap`` a restart ``r > 0``
instead fits a resample of the dataset's rows, drawn with replacement from
``cell_seed(root, "bootstrap", ..., replicate, r)``; restart 0 is always the dataset itself.

Batching. A task holds up to ``spec.batch`` datasets of one n and one column list (universes
with the same columns share tasks) and every cell on them: each dataset is drawn, and its
artefact checks computed, once, and each learner fits all of its cells in the task with one
``fit_many`` call. The grouping depends on the spec alone (never on workers or on what is
already stored), and a task's rows are committed together, so a resumed sweep refits exactly
the batches that were lost and gets the same numbers.

Fitting a task (its datasets, fits and scores) is ``fitting``'s, in the executor's workers;
summaries of the stored rows (curves, targets, Fig 8's samples to target) are ``curves``'.
"""
from __future__ import annotations

import dataclasses
import json
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import contract, curves, data, deadline, executor, learners, runs, universes
from .errors import InputError, expect_int
from .fitting import run_task

Spec = tuple[str, dict[str, Any]]
# Failures of a plug-in (not of the data) that stop a sweep at its pre-flight fit, before any run.


class RepeatedRestartWarning(UserWarning):
    """Restarts of a deterministic learner on the same data would repeat one fit; not run."""


def canonical(params: dict[str, Any]) -> str:
    """Parameters as compact JSON with sorted keys: the text form stored in rows and cell keys."""
    return json.dumps(params, sort_keys=True, separators=(",", ":"), default=str)


MAX_VALUES = 10_000  # values a range may hold (its list is made, and a sweep runs every one)


def parse_range(text: str, where: str = "--samples") -> list[int]:
    """Integers from ``a:b`` (a to b inclusive), ``a:b:step``, or a list ``a,b,c``; at most
    ``MAX_VALUES`` of them, counted before the list is made."""
    text = text.strip()
    try:
        if ":" in text:
            parts = [int(p) for p in text.split(":")]
            if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] < 1):
                raise ValueError
            start, stop, step = parts[0], parts[1], parts[2] if len(parts) == 3 else 1
            values: Sequence[int] = range(start, stop + 1, step)
        else:
            values = [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise InputError(f"{where}: expected a:b, a:b:step or a,b,c of integers, got {text!r}") from None
    if len(values) > MAX_VALUES:
        raise InputError(f"{where} {text}: {len(values)} values, more than the limit of {MAX_VALUES}; "
                         f"use a step (a:b:step) or a list a,b,c")
    if not values:
        raise InputError(f"{where}: {text!r} holds no values")
    return list(values)


@dataclass
class SweepSpec:
    """What a sweep fits: every universe x learner x samples x datasets x restarts.

    ``universes`` and ``learners`` are ``(name, params)`` pairs; ``seed`` is the root of every
    stream; ``bootstrap`` makes restarts fit row resamples; ``sortnregress`` adds the
    sortnregress baseline's metrics to every row (columns ``sortnregress_<metric>``) as the
    artefact check; ``standardize`` gives every learner (the sortnregress check included) each
    dataset standardised (``standardized``) instead of as sampled; ``batch`` caps the datasets per
    task (it fixes the ``fit_many`` batches, so it is part of what the results are).
    """

    universes: list[Spec]
    learners: list[Spec]
    samples: list[int]
    datasets: int = 10
    restarts: int = 1
    seed: int = 0
    bootstrap: bool = False
    sortnregress: bool = False
    standardize: bool = False
    batch: int = 64

    def __post_init__(self) -> None:
        self.universes = [_pair(u, "--universe") for u in self.universes]
        self.learners = [(learners.canonical(name), learners.coerce(learners.canonical(name), params))
                         for name, params in (_pair(lrn, "--learner") for lrn in self.learners)]
        self.samples = list(self.samples)
        for field_name in ("universes", "learners", "samples"):
            if not getattr(self, field_name):
                raise InputError(f"sweep: {field_name} is empty; give at least one")
        self.samples = sorted({expect_int("--samples", n) for n in self.samples})
        for name in ("datasets", "restarts", "batch"):
            expect_int(f"--{name}", getattr(self, name))
        expect_int("--seed", self.seed, 0)
        for name in ("bootstrap", "sortnregress", "standardize"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"--{name}: expected true or false, got {getattr(self, name)!r}")

    def to_dict(self) -> dict[str, Any]:
        """The spec as JSON-able data (for the manifest)."""
        out = asdict(self)
        out["universes"] = [[name, params] for name, params in self.universes]
        out["learners"] = [[name, params] for name, params in self.learners]
        return out

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> "SweepSpec":
        """The spec back from ``to_dict`` output (as read from a manifest)."""
        return cls(**{**raw, "universes": [tuple(u) for u in raw["universes"]],
                      "learners": [tuple(lrn) for lrn in raw["learners"]]})


def _pair(item: Any, where: str) -> Spec:
    if isinstance(item, str):
        return item, {}
    try:
        name, params = item
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected (name, params), got {item!r}") from None
    if not isinstance(name, str) or not isinstance(params, dict):
        raise InputError(f"{where}: expected (name: str, params: dict), got {item!r}")
    return name, dict(params)


@dataclass(frozen=True)
class Cell:
    """One fit: a universe (resolved parameters), a learner, n, a dataset replicate, a restart."""

    universe: str
    universe_params: str
    learner: str
    learner_params: str
    n: int
    replicate: int
    restart: int

    @property
    def key(self) -> str:
        """The cell's unique key in the results table."""
        return (f"{self.universe}{self.universe_params}|{self.learner}{self.learner_params}"
                f"|n={self.n}|replicate={self.replicate}|restart={self.restart}")

    def data_seed(self, root: int) -> np.random.SeedSequence:
        """The stream of this cell's dataset, shared by every learner and restart."""
        return data.cell_seed(root, "data", *universes.stream_keys(self.universe, self.universe_params), self.n,
                              self.replicate)

    def learner_seed(self, root: int) -> int:
        """The seed a non-deterministic learner gets for this replicate and restart (32 bits)."""
        ss = data.cell_seed(root, "learner", *universes.stream_keys(self.universe, self.universe_params), self.n,
                            self.replicate, self.restart)
        return int(ss.generate_state(1, np.uint32)[0])

    def bootstrap_seed(self, root: int) -> np.random.SeedSequence:
        """The stream of this restart's row resample (used when the sweep bootstraps)."""
        return data.cell_seed(root, "bootstrap", *universes.stream_keys(self.universe, self.universe_params), self.n,
                              self.replicate, self.restart)


@dataclass(frozen=True)
class LearnerPlan:
    """One learner of a sweep: its parameters, whether the sweep seeds it, and its restarts."""

    name: str
    params: dict[str, Any]
    text: str  # canonical(params), as stored in rows
    seeded: bool
    restarts: int


@dataclass(frozen=True)
class Task:
    """Every fit on a batch of datasets of one n and one set of columns: all learners, all
    their restarts. Datasets are ``(universe, universe_params, n, replicate)``."""

    root: int
    bootstrap: bool
    sortnregress: bool
    standardize: bool
    learners: tuple[LearnerPlan, ...]
    datasets: tuple[tuple[str, str, int, int], ...]
    fit_timeout: float | None = None  # seconds per fit (``deadline``); None: no limit

    @property
    def cells(self) -> list[Cell]:
        """The task's cells, learner by learner."""
        return [Cell(u, up, lp.name, lp.text, n, rep, r) for lp in self.learners
                for u, up, n, rep in self.datasets for r in range(lp.restarts)]


@dataclass
class Plan:
    """A spec expanded: its cells in order, the tasks that fit them, and notes for the user."""

    spec: SweepSpec
    cells: list[Cell]
    tasks: list[Task]
    notes: list[str] = field(default_factory=list)
    universe_params: list[dict[str, Any]] = field(default_factory=list)  # resolved, defaults included
    learner_params: list[dict[str, Any]] = field(default_factory=list)  # resolved, defaults included


def _learner_plan(spec: SweepSpec, name: str, params: dict[str, Any], notes: list[str]) -> LearnerPlan:
    learners.get(name, **params)  # validates the parameters
    cls = learners.learner_class(name)
    missing = cls.unavailable()
    if missing:
        raise InputError(f"--learner {missing}")
    seeded = not cls.deterministic and cls.seed_param in cls.param_defaults() and cls.seed_param not in params
    restarts = spec.restarts
    if spec.restarts > 1 and not seeded and not spec.bootstrap:
        why = "is deterministic" if cls.deterministic else "has a fixed seed"
        which = "restart 1" if spec.restarts == 2 else f"restarts 1..{spec.restarts - 1}"
        notes.append(f"{name} {why}: {which} would repeat restart 0 on the same data, so only "
                     "restart 0 is run (bootstrap resampling gives restarts new data)")
        restarts = 1
    return LearnerPlan(name, params, canonical(params), seeded, restarts)


def _check_without_truth(spec: SweepSpec, lplans: Sequence[LearnerPlan], universe: str) -> None:
    """Refuse what needs a true graph when a universe has none: the sortnregress check (it is
    scored) and a learner parameter taken from the truth (``Learner.from_truth``) not given."""
    if spec.sortnregress:
        raise InputError(f"--sortnregress scores a baseline against the true graph, and universe {universe} has "
                         f"none; leave it out")
    for lp in lplans:
        missing = [p for p in learners.learner_class(lp.name).from_truth if lp.params.get(p) is None]
        if missing:
            raise InputError(f"--learner {lp.name}: its {missing[0]} comes from the true graph, and universe "
                             f"{universe} has none; give it as {lp.name}:{missing[0]}=VALUE")


def plan(spec: SweepSpec) -> Plan:
    """Expand a spec into cells and batched tasks; unknown universes or learner parameters are
    InputErrors raised here, before anything runs.

    Tasks group the datasets of one n and one column list (universes with the same columns
    share tasks), at most ``spec.batch`` datasets each; every learner fits all of a task's
    datasets, so each dataset is drawn, and its artefact checks computed, once per task.
    """
    resolved, no_truth = [], []
    for name, params in spec.universes:
        u = universes.get(name, **params)
        for n in {min(spec.samples), max(spec.samples)}:  # sizes and memory, before anything runs
            u.check_samples(n, "--samples")
        resolved.append((u.name, canonical(u.params), tuple(u.observed)))
        no_truth += [] if u.has_truth else [u.name]
    if len(set(resolved)) < len(resolved):
        raise InputError("--universe: the same universe (with the same parameters) is given twice")
    notes: list[str] = []
    lplans = tuple(_learner_plan(spec, name, params, notes) for name, params in spec.learners)
    if no_truth:
        _check_without_truth(spec, lplans, no_truth[0])
    if len({(lp.name, lp.text) for lp in lplans}) < len(lplans):
        raise InputError("--learner: the same learner (with the same parameters) is given twice")
    cells = [Cell(u, up, lp.name, lp.text, n, rep, r) for u, up, _ in resolved for lp in lplans
             for n in spec.samples for rep in range(spec.datasets) for r in range(lp.restarts)]
    groups: dict[tuple[int, tuple[str, ...]], list[tuple[str, str, int, int]]] = {}
    for n in spec.samples:
        for u, up, columns in resolved:
            groups.setdefault((n, columns), []).extend((u, up, n, rep) for rep in range(spec.datasets))
    tasks = [Task(spec.seed, spec.bootstrap, spec.sortnregress, spec.standardize, lplans,
                  tuple(group[i:i + spec.batch]))
             for group in groups.values() for i in range(0, len(group), spec.batch)]
    per_cell = "set per cell (the learner_seed column)"
    return Plan(spec, cells, tasks, notes, [json.loads(text) for _, text, _ in resolved],
                [learners.get(lp.name, **lp.params).get_params()
                 | ({learners.learner_class(lp.name).seed_param: per_cell} if lp.seeded else {}) for lp in lplans])


def run(spec: SweepSpec, run_dir: str | Path, *, backend: str = "local", jobs: int | None = None,
        scheduler: Any = None, progress: bool | None = None, command: list[str] | None = None,
        kind: str = "curve", details: dict[str, Any] | None = None, force: bool = False,
        fit_timeout: float | None = None) -> pd.DataFrame:
    """Run (or resume) a sweep into ``run_dir`` and return all its rows (``runs.load``).

    Cells already in the store are not recomputed; a store made for a different spec or kind is
    an InputError, and an empty or corrupt ``results.sqlite`` a ``runs.CorruptStore`` error
    (``force`` sets it aside and starts over). Each completed task's rows are committed in one
    transaction, so killing the process at any moment loses only the tasks still running; a run
    directory that this call created and that holds no cell when it fails is removed, and a
    Ctrl-C is ``errors.Interrupted`` (``RunStore.running``). The plan's
    notes (deterministic restarts) are written to the manifest and issued as warnings.
    ``details`` adds fields to the manifest (not compared on resume); ``kind`` names the run
    ("curve", "scale"). ``progress`` is ``executor.progress``'s ``enabled``: by default a bar
    on a terminal, else a plain line on stderr every few seconds.

    ``fit_timeout`` (seconds, None for no limit) limits each fit (``fit_datasets``): one past it is a
    failed cell, "FitTimeout: timed out after S s", and the sweep goes on. It is recorded in the
    manifest but is not part of the spec: a resume may change it (cells stored as timed out stay
    so). Plug-in learners get a pre-flight fit first (``contract.preflight``).
    """
    fit_timeout = deadline.check_seconds(fit_timeout)
    p = plan(spec)
    for note in p.notes:
        warnings.warn(note, RepeatedRestartWarning, stacklevel=2)
    contract.preflight(p, fit_timeout)
    store = runs.RunStore(run_dir, kind, spec.to_dict(), command=command, notes=p.notes,
                          details={"universe_params": p.universe_params, "learner_params": p.learner_params,
                                   **({"fit_timeout": fit_timeout} if fit_timeout is not None else {}),
                                   **(details or {})},
                          expected_cells=len(p.cells), force=force)
    with store.running():
        done = store.done()
        todo = [dataclasses.replace(t, fit_timeout=fit_timeout) for t in p.tasks
                if not all(c.key in done for c in t.cells)]
        ran = 0
        stored = len(p.cells) - sum(len(t.cells) for t in todo)
        with executor.progress(f"{kind} {run_dir}", len(p.cells), stored, enabled=progress) as advance:
            for _, rows in executor.run_tasks(run_task, todo, backend=backend, jobs=jobs,
                                              scheduler=scheduler):
                store.write(rows)
                ran += len(rows)
                advance(len(rows))
    store.finish(cells_run=ran)
    return runs.load(run_dir)


# -- scale (the paper's Fig 8): samples needed to reach a target, against a parameter ---------

def scale_spec(universe: str, param: str, values: Sequence[Any], learners_: Sequence[Spec], *,
               max_samples: int = 30, universe_params: dict[str, Any] | None = None,
               **spec_fields: Any) -> SweepSpec:
    """The sweep behind ``scale``: the family ``universe`` at each ``param`` value (other
    parameters from ``universe_params``), every n in 1..max_samples, and the given learners.
    ``spec_fields`` (datasets, seed, restarts, ...) pass to SweepSpec."""
    if isinstance(max_samples, bool) or not isinstance(max_samples, int) or not 1 <= max_samples <= MAX_VALUES:
        raise InputError(f"--max-samples: expected an integer in 1..{MAX_VALUES} (every n up to it is fitted), "
                         f"got {max_samples!r}")
    base = dict(universe_params or {})
    table = universes.get(universe, **base).table
    if table is not None:  # a dataset universe: fixed rows and columns, no family parameter to vary
        raise InputError(f"--universe {universe}: a table of {len(table)} real rows has no parameter for scale to "
                         f"vary (scale fits a family, such as paper-scaling, at each value of a parameter such as "
                         f"nodes); for your data's curve against n, run curve -u {universe} --samples a,b,c")
    return SweepSpec(universes=[(universe, {**base, param: v}) for v in values],
                     learners=list(learners_), samples=list(range(1, max_samples + 1)), **spec_fields)


def run_scale(universe: str, param: str, values: Sequence[Any], target: str, run_dir: str | Path, *,
              learners_: Sequence[Spec] = (("notears-lasso", {}),), max_samples: int = 30,
              universe_params: dict[str, Any] | None = None, backend: str = "local", jobs: int | None = None,
              scheduler: Any = None, progress: bool | None = None, command: list[str] | None = None,
              force: bool = False, fit_timeout: float | None = None, **spec_fields: Any) -> pd.DataFrame:
    """Run (or resume) the ``scale_spec`` sweep into ``run_dir`` and return its rows; the target
    is checked before anything runs and is recorded in the manifest (it is analysis, so changing
    it reuses the stored cells). ``fit_timeout`` passes to ``run``."""
    curves.parse_target(target)
    spec = scale_spec(universe, param, values, learners_, max_samples=max_samples,
                      universe_params=universe_params, **spec_fields)
    return run(spec, run_dir, backend=backend, jobs=jobs, scheduler=scheduler, progress=progress,
               command=command, kind="scale", details={"scale": {"param": param, "target": target}}, force=force,
               fit_timeout=fit_timeout)


def scale(universe: str, param: str, values: Sequence[Any], target: str, run_dir: str | Path, *,
          seed: int = 0, **options: Any) -> pd.DataFrame:
    """Fig 8: ``run_scale`` (``options`` pass to it) and ``curves.samples_to_target`` of its rows."""
    rows = run_scale(universe, param, values, target, run_dir, seed=seed, **options)
    return curves.samples_to_target(rows, target, by=param)
