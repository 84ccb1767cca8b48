"""Action methods as objects that own their options: :class:`Refine`, :class:`Grid`,
:class:`Robust`, :class:`QLearning` (frozen dataclasses, validated when built).

``solve_action(..., method=Robust(n_samples=128))`` runs that method with those options. The
names ``"refine"``, ``"grid"``, ``"robust"``, ``"qlearning"`` stand for the default objects, and
keyword options given with a name (``method="robust", n_samples=128``) set that object's fields
(:func:`resolve_method`); an option the method does not have is an error, never ignored.

Options shared by every method (the allowed finger distances, omega_max, delta) and the seed are
arguments of :func:`jaxpivot.action.solve.solve_action` itself: they describe the task, not how
it is solved. Refine and Grid are deterministic; Robust and QLearning use the seed.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

from jaxpivot._checks import MAX_DRAWS
from jaxpivot.action.noise import NoiseModel, noise_scales
from jaxpivot.errors import InvalidInputError

__all__ = ["Grid", "QLearning", "Refine", "Robust", "METHODS", "resolve_method"]


def _number(method: str, name: str, value, *, integer: bool = False) -> float | int:
    """``value`` as a finite float (or an int), else InvalidInputError naming the option."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(value, bool) or not math.isfinite(x) or (integer and not x.is_integer()):
        kind = "an integer" if integer else "a finite real number"
        raise InvalidInputError(f"{method}.{name} must be {kind}, got {value!r}")
    return int(x) if integer else x


def _check(obj, name: str, ok, allowed: str, *, integer: bool = False) -> None:
    """Validate and normalise field ``name`` of ``obj``: ``ok(x)`` must hold (``allowed`` says)."""
    x = _number(type(obj).__name__, name, getattr(obj, name), integer=integer)
    if not ok(x):
        raise InvalidInputError(
            f"{type(obj).__name__}.{name} must be {allowed}, got {getattr(obj, name)!r}"
        )
    object.__setattr__(obj, name, x)


_POSITIVE = (lambda x: x > 0, "> 0")
_AT_LEAST_1 = (lambda x: x >= 1, ">= 1")
_DRAWS = (lambda x: 1 <= x <= MAX_DRAWS, f"in [1, {MAX_DRAWS}]")


@dataclasses.dataclass(frozen=True)
class Refine:
    """Coarse grid, then Newton's method on omega0 per finger distance (the default method).

    Attributes:
        grid_step: the largest spacing of the coarse omega0 grid, rad/s (default 1.5; the
            point count is rounded up to a multiple of 8, so that tasks share a kernel).
        max_iter: Newton/bisection iterations per root, at most (default 16).
    """

    grid_step: float = 1.5
    max_iter: int = 16
    name: ClassVar[str] = "refine"

    def __post_init__(self) -> None:
        _check(self, "grid_step", *_POSITIVE)
        _check(self, "max_iter", *_AT_LEAST_1, integer=True)


@dataclasses.dataclass(frozen=True)
class Grid:
    """Every (d, omega0) of a fine grid in one batched call; the widest success run wins.

    Attributes:
        grid_step: spacing of the omega0 grid, rad/s (default 0.05).
    """

    grid_step: float = 0.05
    name: ClassVar[str] = "grid"

    def __post_init__(self) -> None:
        _check(self, "grid_step", *_POSITIVE)


@dataclasses.dataclass(frozen=True)
class Robust:
    """Among refine's success intervals, the action most likely to succeed under ``noise``.

    See :mod:`jaxpivot.action.robust` for the Monte Carlo estimate.

    Attributes:
        noise: the execution errors, a :class:`NoiseModel` (default ``NoiseModel.paper()``);
            robust uses its finger_distance, theta0 and speed spreads (see
            :func:`jaxpivot.action.noise.noise_scales`; a friction error is refused).
        n_samples: Monte Carlo draws per candidate in the first stage (default 64; the second
            stage uses as many swings in all).
        grid_step: refine's coarse omega0 grid spacing, rad/s (default 1.5).
        max_iter: refine's Newton iterations per root (default 16).
        n_cand: evenly spaced candidate velocities across each success interval (default 5).
        n_final: candidates re-estimated in the second stage, besides refine's own (default 4).
    """

    noise: NoiseModel = dataclasses.field(default_factory=NoiseModel.paper)
    n_samples: int = 64
    grid_step: float = 1.5
    max_iter: int = 16
    n_cand: int = 5
    n_final: int = 4
    name: ClassVar[str] = "robust"

    def __post_init__(self) -> None:
        noise_scales(self.noise)  # validates: a NoiseModel without friction error
        _check(self, "n_samples", *_DRAWS, integer=True)
        _check(self, "grid_step", *_POSITIVE)
        for name in ("max_iter", "n_cand", "n_final"):
            _check(self, name, *_AT_LEAST_1, integer=True)

    def search(self) -> Refine:
        """The refine search whose success intervals the candidates come from."""
        return Refine(grid_step=self.grid_step, max_iter=self.max_iter)


@dataclasses.dataclass(frozen=True)
class QLearning:
    """The paper's tabular Q-learning (see :mod:`jaxpivot.action.qlearning`).

    Attributes:
        epsilon: exploration probability of the epsilon-greedy policy, in [0, 1] (default 0.1).
        omega_step: spacing of the action grid in omega, rad/s (default 0.1).
        learning_rate: in (0, 1] (default 0.5).
        q_init: optimistic initial value, in [0, 1) (default 0.99).
        batch: episodes per JAX call, >= 1 (default 32; at most the number of actions is used).
        max_episodes: episode budget, >= 1 (default None: 2 |A| + patience).
        patience: episodes the greedy success must stay unchanged, >= 0 (default 100).
    """

    epsilon: float = 0.1
    omega_step: float = 0.1
    learning_rate: float = 0.5
    q_init: float = 0.99
    batch: int = 32
    max_episodes: int | None = None
    patience: int = 100
    name: ClassVar[str] = "qlearning"

    def __post_init__(self) -> None:
        _check(self, "epsilon", lambda x: 0 <= x <= 1, "in [0, 1]")
        _check(self, "omega_step", *_POSITIVE)
        _check(self, "learning_rate", lambda x: 0 < x <= 1, "in (0, 1]")
        _check(self, "q_init", lambda x: 0 <= x < 1, "in [0, 1)")
        _check(self, "batch", *_AT_LEAST_1, integer=True)
        if self.max_episodes is not None:
            _check(self, "max_episodes", *_AT_LEAST_1, integer=True)
        _check(self, "patience", lambda x: x >= 0, ">= 0", integer=True)

    def episode_budget(self, n_actions: int) -> int:
        """``max_episodes``, or ``2 n_actions + patience`` when None."""
        return 2 * n_actions + self.patience if self.max_episodes is None else self.max_episodes


Method = Refine | Grid | Robust | QLearning
METHODS: dict[str, type] = {m.name: m for m in (Refine, Grid, Robust, QLearning)}


def options_of(method) -> tuple[str, ...]:
    """The option names (fields) of a method class or object."""
    return tuple(f.name for f in dataclasses.fields(method))


def resolve_method(method="refine", **options) -> Method:
    """The method object for ``method`` (a name or an object) with ``options`` applied.

    An option given as None keeps the method's default. An option the method does not take
    raises :class:`InvalidInputError` naming it, the method and the options the method takes.
    """
    if isinstance(method, str):
        if method not in METHODS:
            raise InvalidInputError(f"method must be one of {tuple(METHODS)}, got {method!r}")
        cls, base = METHODS[method], None
    elif isinstance(method, tuple(METHODS.values())):
        cls, base = type(method), method
    else:
        raise InvalidInputError(
            f"method must be a name in {tuple(METHODS)} or one of Refine, Grid, Robust, "
            f"QLearning; got {method!r}"
        )
    given = {k: v for k, v in options.items() if v is not None}
    unknown = sorted(set(given) - set(options_of(cls)))
    if unknown:
        raise InvalidInputError(
            f"option{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} do"
            f"{'' if len(unknown) > 1 else 'es'} not apply to method {cls.name!r}, which takes "
            f"{', '.join(options_of(cls))}"
        )
    return cls(**given) if base is None else dataclasses.replace(base, **given)
