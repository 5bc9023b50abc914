"""``causalbench learners check SPEC``: the learner contract (``learners.Learner``'s docstring) run
on a few small seeded datasets, one verdict per part.

The parts, in order (a part is skipped when an earlier one failed before it could be tried):

- ``import``: the spec resolves to a class, which can run here (``unavailable()`` is empty);
- ``parameters``: every parameter has a default, the given ones are known and typed by them;
- ``fit``: a fit of each dataset returns (the plug-in's own exceptions fail it);
- ``shape``: the output is d x d on each dataset;
- ``values``: no NaN or infinite weight, a 0/1 adjacency without self-loops;
- ``output``: the graph is what the class declares (a DAG has no cycle; a CPDAG's directed
  edges none);
- ``determinism``: two fits of the first dataset with the same seed (``seed`` or
  ``random_state``, set to ``CHECK_SEED``) agree, adjacency exactly and weights to 1e-9; a
  learner without a seed parameter must agree with itself without one.

The datasets are ``datasets`` draws of ``samples`` rows from ``universe`` (by default a
linear-Gaussian ER graph on 5 variables), seeded by ``data.cell_seed(seed, "learners-check",
...)``. Fits go through ``fitting.fit_datasets``, the sweep's own path, with an optional time limit.

A sweep runs a part of the contract too, before it creates a run: ``preflight`` fits each plug-in
once on the sweep's own data.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from . import data, fitting, learners, universes
from .errors import InputError
from .learners.adapter import ContractError, PluginError
from .learners.base import NotConvergedWarning
from .learners.command import CommandError

if TYPE_CHECKING:  # sweep imports this module for its pre-flight fits
    from . import sweep

DEFAULT_UNIVERSE = "er-linear:nodes=5,edges_per_node=1"
CHECK_SEED = 12345
PARTS = ("import", "parameters", "fit", "shape", "values", "output", "determinism")
STAGES = ("fit", "shape", "values", "output")  # the parts a fit passes through, in order
# Failures of a plug-in (not of the data) that stop a sweep at its pre-flight fit, before any run.
BROKEN = (ContractError, PluginError, CommandError)
PREFLIGHT_ROWS = 20  # the pre-flight fit's n: the smallest sampled n >= this, else the largest


@dataclass
class Verdict:
    """One part of the contract: passed (True), failed (False) or not reached (None), and why."""

    part: str
    ok: bool | None
    detail: str

    def line(self) -> str:
        """The verdict as one line: ``PASS shape: 5 x 5 on 3 datasets``."""
        word = {True: "PASS", False: "FAIL", None: "SKIP"}[self.ok]
        return f"{word} {self.part}: {' '.join(self.detail.split())}"


def _stage(exc: BaseException) -> str:
    """The part a failed fit failed at."""
    return exc.check if isinstance(exc, ContractError) and exc.check in STAGES else "fit"


def check(spec: str, *, universe: str = DEFAULT_UNIVERSE, samples: int = 200, datasets: int = 3,
          seed: int = 0, fit_timeout: float | None = None) -> list[Verdict]:
    """The verdicts of the contract parts (``PARTS``) for a learner spec on small data."""
    out: list[Verdict] = []

    def rest(reason: str) -> list[Verdict]:
        return out + [Verdict(p, None, reason) for p in PARTS[len(out):]]

    u = universes.from_spec(universes.absolute_spec(universe))
    u.check_samples(samples, "--samples")
    Xs = [u.sample(samples, data.cell_seed(seed, "learners-check", *universes.stream_keys(u.name, u.params), i))
          for i in range(datasets)]
    try:
        name, params = learners.parse_spec(spec)
        cls = learners.learner_class(name)
        missing = cls.unavailable()
        if missing:
            raise InputError(missing)
    except InputError as exc:
        out.append(Verdict("import", False, str(exc)))
        return rest("the learner could not be imported")
    out.append(Verdict("import", True, f"{name}: class {cls.__name__} ({cls.source}), output {cls.output}"))
    try:
        params = learners.coerce(name, params)
        shown = learners.get(name, **params).get_params()
    except InputError as exc:
        out.append(Verdict("parameters", False, str(exc)))
        return rest("its parameters are wrong")
    out.append(Verdict("parameters", True, ", ".join(f"{k}={v!r}" for k, v in shown.items()) or "none"))
    results = fitting.fit_datasets(name, params, [{}] * len(Xs), Xs, fit_timeout)
    failures = {stage: [(i, r) for i, r in enumerate(results) if isinstance(r, BaseException) and _stage(r) == stage]
                for stage in STAGES}
    d = len(u.observed)
    where = f"{datasets} dataset(s) of {u.name} (n = {samples}, {d} variables)"
    for k, stage in enumerate(STAGES):
        if failures[stage]:
            i, exc = failures[stage][0]
            out.append(Verdict(stage, False, f"dataset {i}: {exc}"))
        elif any(failures[s] for s in STAGES[:k]):
            out.append(Verdict(stage, None, "no dataset got this far"))
        else:
            times = [r.info_.seconds for r in results if not isinstance(r, BaseException)]
            detail = {"fit": f"{where}" + (f", {np.mean(times):.3g} s per fit" if times else ""), "shape": f"{d} x {d} on every dataset",
                      "values": "finite weights, a 0/1 adjacency without self-loops",
                      "output": f"a {cls.output} on every dataset"}[stage]
            out.append(Verdict(stage, True, detail))
    if any(isinstance(r, BaseException) for r in results):
        return out + [Verdict("determinism", None, "a fit failed")]
    out.append(_determinism(name, params, cls, Xs[0], fit_timeout))
    return out


def _determinism(name: str, params: dict[str, Any], cls: type[learners.Learner], X: Any,
                 fit_timeout: float | None) -> Verdict:
    seeded = cls.seed_param in cls.param_defaults()
    extra = {cls.seed_param: CHECK_SEED} if seeded else {}
    (first,), (second,) = (fitting.fit_datasets(name, {**params, **extra}, [{}], [X], fit_timeout) for _ in range(2))
    if isinstance(first, BaseException) or isinstance(second, BaseException):
        return Verdict("determinism", False, f"a repeated fit failed: {first if isinstance(first, BaseException) else second}")
    same = (np.array_equal(first.adjacency_, second.adjacency_)
            and np.allclose(first.weights_, second.weights_, rtol=1e-9, atol=1e-12))
    how = f"two fits with {cls.seed_param}={CHECK_SEED}" if seeded else "two fits (it has no seed parameter)"
    if same:
        return Verdict("determinism", True, f"{how} agree")
    hint = "" if seeded else "; give it a seed or random_state parameter that fixes its randomness"
    return Verdict("determinism", False, f"{how} differ{hint}")


def preflight(p: sweep.Plan, fit_timeout: float | None = None) -> None:
    """Fit each plug-in learner (a learner not of the bank) once, on the data of its first cell
    at the smallest sampled n of at least ``PREFLIGHT_ROWS`` (else the largest), replicate 0, as
    the sweep would fit it; a plug-in that breaks its contract there (``BROKEN``: a wrong shape,
    NaN, a cycle in a declared DAG, an exception of its own, a failing command) is an InputError
    before any run is created. Other failures (a data error, a timeout) are left to the cells."""
    n = min((m for m in p.spec.samples if m >= PREFLIGHT_ROWS), default=max(p.spec.samples))
    for lp in p.tasks[0].learners if p.tasks else ():
        if not learners.is_plugin(lp.name):
            continue
        cell = next(c for c in p.cells if c.learner == lp.name and c.learner_params == lp.text and c.n == n)
        X = fitting.cell_data(cell, p.spec.seed)
        extra = fitting.cell_extras(lp, cell.learner_seed(p.spec.seed) if lp.seeded else None, cell)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotConvergedWarning)
            (result,) = fitting.fit_datasets(lp.name, lp.params, [extra], [fitting.standardized(X) if p.spec.standardize else X],
                                             fit_timeout)
        if isinstance(result, BROKEN):
            raise InputError(f"--learner {lp.name}: its pre-flight fit ({cell.universe}, n = {n}, replicate 0) "
                             f"failed, so no run was started: {result}")
