"""Named RL scenarios: the world, what the policy sees, the A2C budget and the ``tie`` defaults.

A scenario is a set of defaults for ``spec.make_spec`` (any ``RLSpec`` field); a run's own
settings override them. ``rl`` and ``tie`` default to ``sar-sites``, the fair test of causal
knowledge; ``reproduce rl`` runs ``paper``. The fair scenarios first:

* ``sar-sites`` (unknown sites): every episode draws its movability rule from a declared family
  over the visible features (``mechanisms``; by default ``and-or``: texture alone, shape alone,
  AND, OR and their complements, so no object type is movable in every site), so no policy can
  memorise one map. Every agent sees the features and the push history (``push_history``: which
  objects were pushed and moved, or pushed and stuck with room to move); the oracle's belief is
  the episode's rule, the online agent's the exact posterior over the family from the episode's
  pushes so far, and the none agent has neither (A2C, or A2C with an LSTM). The camera, the
  room and A2C are ``sar-camera``'s, and a wasted push costs ``bump_steps`` more steps.
* ``sar-shift`` (a shifted correlate): universe ``sar-shift``, in which colour is a child of the
  causes of movability (AND of texture and shape, flip 0.05), a 95% predictor of movability in
  training that does not cause it; a second evaluation world draws colour independently
  (``shift``). Every agent sees every feature and the push history.

The older scenarios:

* ``paper``: the paper's world as its code built it. Objects show only once bumped, the room's
  sides are fixed (B, F, G, K movable), bumps are free, the policy is blind to the feature
  channels, and A2C runs the paper's hyperparameters. Position alone says where to push, so
  causal knowledge has little to add (docs/rl.md).
* ``sar-camera``: a camera shows every object within radius 3 before it is touched, with its
  features to every agent and its belief to the causal ones, on the map and in an egocentric
  window (``local``) around the robot; each room side's object is drawn per episode (its
  movability follows the universe's mechanism, one entrance always open); a bump into an
  immovable object costs its step. A2C takes more, smaller updates than the paper's (``a2c``)
  so that it learns within the default ``tie`` budget, and evaluation uses 256 fixed episodes.
* ``sar-blind``: ``sar-camera`` with the policy blind to the feature channels, so what is movable
  reaches it only through the belief, and each immovable bump costs one extra step. The oracle
  is handed labels the baseline cannot see: this is not a fair test of causal knowledge.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ...errors import InputError


@dataclass(frozen=True)
class TieDefaults:
    """What ``tie`` runs in a scenario unless told otherwise: the learned agents' discovery sizes
    and learners, whether the online agent runs, the algorithms of the model-free (none) arms."""

    samples: tuple[int, ...] = (2, 8, 32)
    learners: tuple[str, ...] = ("ges",)
    online: bool = False
    baselines: tuple[str, ...] = ("a2c",)


@dataclass(frozen=True)
class Scenario:
    """A scenario: what it is for (``description``), its default universe, its ``RLSpec``
    defaults (``settings``), the ``tie`` budget and defaults, and the MGR whose first reaching
    (``evaluation.summarise_curve``) measures learning speed (``target``)."""

    description: str
    universe: str
    settings: dict[str, Any] = field(default_factory=dict)
    tie_timesteps: int = 500_000
    target: float = 0.9
    tie: TieDefaults = TieDefaults()


SCENARIOS: dict[str, Scenario] = {
    "sar-sites": Scenario(
        "Unknown sites: each episode draws its movability rule from a declared family over the visible features; "
        "every agent sees the features and the push history; a wasted push costs three extra steps.",
        "paper-3var-two-parents",
        {"view_radius": 3, "random_sides": True, "show_features": True, "immovable_penalty": 0.0, "bump_steps": 3,
         "mechanisms": ("and-or",), "push_history": True,
         "envs": 32, "a2c": {"n_steps": 16, "learning_rate": 1e-3}, "eval_every": 50_000,
         "eval_episodes": 256, "stop_after": 0},
        tie_timesteps=500_000, target=0.85,
        tie=TieDefaults(samples=(), online=True)),
    "sar-shift": Scenario(
        "Shifted correlates: colour, a child of texture and shape, predicts movability in training and is drawn "
        "independently in a second evaluation world; every agent sees every feature and the push history.",
        "sar-shift",
        {"view_radius": 3, "random_sides": True, "show_features": True, "immovable_penalty": 0.0, "bump_steps": 1,
         "push_history": True, "shift": ("colour",),
         "envs": 32, "a2c": {"n_steps": 16, "learning_rate": 1e-3}, "eval_every": 50_000,
         "eval_episodes": 256, "stop_after": 0},
        # target 0.85 by measurement: in the 10-seed study none of the 20 runs reached 0.9, and every one
        # reached 0.85 (docs/rl.md)
        tie_timesteps=500_000, target=0.85,
        tie=TieDefaults(samples=(4, 16, 64, 256), learners=("ges", "pc", "notears-linear", "sortnregress"))),
    "paper": Scenario("The paper's world and A2C: objects revealed by bumping, fixed room sides, free bumps, "
                      "features hidden from the policy.", "paper-2var-connected"),
    "sar-camera": Scenario(
        "Camera of radius 3 with an egocentric window, room sides drawn per episode, features shown to every "
        "agent and the belief to the causal ones; A2C with more, smaller updates; 256 evaluation episodes.",
        "paper-3var-two-parents",
        {"view_radius": 3, "random_sides": True, "show_features": True, "immovable_penalty": 0.0,
         "envs": 32, "a2c": {"n_steps": 16, "learning_rate": 1e-3}, "eval_every": 50_000,
         "eval_episodes": 256, "stop_after": 0},
        tie_timesteps=500_000),
    "sar-blind": Scenario(
        "sar-camera with the policy blind to the raw features (movability reaches it only as the digital mind's "
        "belief, the paper's architecture) and a wasted push costing one extra step (bump_steps 1).",
        "paper-3var-two-parents",
        {"view_radius": 3, "random_sides": True, "show_features": False, "immovable_penalty": 0.0, "bump_steps": 1,
         "envs": 32, "a2c": {"n_steps": 16, "learning_rate": 1e-3}, "eval_every": 50_000,
         "eval_episodes": 256, "stop_after": 0},
        tie_timesteps=500_000),
}
"""The registry of scenarios by name."""


def get(name: str) -> Scenario:
    """The scenario called ``name`` (one-line InputError naming the known ones otherwise)."""
    if name not in SCENARIOS:
        raise InputError(f"--scenario: expected one of {', '.join(SCENARIOS)}, got {name!r}")
    return SCENARIOS[name]
