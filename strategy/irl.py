"""The three model-free inverse RL methods of Muelling et al. (2014), section 2.2.

All three compare an expert's rallies with non-expert rallies; none needs a
model of the game:

- :func:`mmg`, maximum margin for game values (Algorithm 2): Abbeel and Ng's
  projection algorithm over the average feature counts of each non-expert
  game.
- :func:`mms`, maximum margin of state values (Algorithm 3): the expert's value
  over a horizon H in every state it met against a k-nearest-neighbour
  estimate of the non-experts' value in the same state. The objective
  ``w^T D - lambda ||w||_2`` with ``||w||_2 <= 1`` (D the summed
  differences) is maximised by ``w = D / ||D||`` for any lambda < ||D||
  (w = 0 beyond), so that is what it returns; an extension measures the margin term in the feature
  covariance instead (see :func:`mms`).
- relative-entropy IRL (Algorithm 4, eq. 2) with a uniform reference
  distribution: importance sampling over the non-expert rallies, weights
  computed in log space, w never renormalised during the ascent. The paper's
  L1 term is :func:`relative_entropy_fit` (split into positive and negative
  parts for L-BFGS-B); the default, :func:`relative_entropy_l2`, puts an L2
  term on standardised counts, its weight chosen by held-out likelihood.

A rally's feature count is the sum of its feature rows: its strokes and its
terminal state (won +1 or lost -1 in the ``terminal`` feature).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from strategy import StrategyError
from strategy.demos import Rally
from strategy.weights import RewardWeights

FloatArray = NDArray[np.float64]
Method = Literal["mmg", "mms", "re"]
METHODS: tuple[Method, ...] = ("mmg", "mms", "re")


class IRLError(StrategyError):
    """The demonstrations do not allow learning (no expert, no non-expert data)."""


@dataclass(frozen=True)
class ExpertSplit:
    """The paper's expert and non-expert sets.

    Attributes:
        expert: The expert's rallies in the competitive condition.
        nonexpert: Every other subject's rallies, and the expert's cooperative ones.
    """

    expert: tuple[Rally, ...]
    nonexpert: tuple[Rally, ...]


def split_expert(rallies: Sequence[Rally], expert: str) -> ExpertSplit:
    """Expert set: ``expert`` in the competitive condition; non-expert set: everyone else
    and the expert's cooperative games (its other games are in neither set)."""
    ex = tuple(r for r in rallies if r.subject == expert and r.condition == "competitive")
    non = tuple(
        r
        for r in rallies
        if r.subject != expert or (r.subject == expert and r.condition == "cooperative")
    )
    if not ex:
        subjects = sorted({r.subject for r in rallies})
        raise IRLError(
            f"no competitive rallies of expert {expert!r} (subjects: {', '.join(subjects)})"
        )
    if not non:
        raise IRLError("no non-expert rallies to compare the expert with")
    return ExpertSplit(ex, non)


def feature_counts(rallies: Sequence[Rally]) -> FloatArray:
    """Feature count of each rally (its rows summed), shape (R, 20)."""
    return np.array([r.features.sum(axis=0) for r in rallies])


# --- MMG ------------------------------------------------------------------------------------


def mmg(
    expert: Sequence[Rally], nonexpert: Sequence[Rally], tol: float = 1e-10, max_iter: int = 5000
) -> FloatArray:
    """Maximum margin for game values (Algorithm 2); returns w (not normalised).

    Each non-expert policy is one game of one player (subject, condition,
    game); its feature count is the mean over that game's rallies. The
    projection algorithm converges to ``w = f_E - f_bar``, with ``f_bar`` the
    point of the policies' convex hull nearest to the expert's count. The
    projection algorithm converges slowly (sublinearly); 5000 steps of a few
    microseconds bring the margin within 0.1 % of ``||w||^2``.
    """
    f_e = feature_counts(expert).mean(axis=0)
    games: dict[tuple[str, str, int], list[Rally]] = {}
    for r in nonexpert:
        games.setdefault((r.subject, r.condition, r.game), []).append(r)
    policies = np.array([feature_counts(g).mean(axis=0) for g in games.values()])
    f_bar = policies[0]  # w^0 = 0 makes every policy the argmin; take the first
    w = f_e - f_bar
    for _ in range(max_iter):
        f = policies[int(np.argmax(policies @ w))]  # argmin_i w^T (f_E - f_i)
        step = f - f_bar
        length2 = float(step @ step)
        if length2 < 1e-18:  # zero-length step: nothing left to project on
            break
        lam = float(np.clip(step @ (f_e - f_bar) / length2, 0.0, 1.0))
        f_bar = f_bar + lam * step
        w_next = f_e - f_bar
        done = np.linalg.norm(w_next - w) < tol
        w = w_next
        if done or np.linalg.norm(w) < tol:
            break
    return w


# --- MMS ------------------------------------------------------------------------------------


def horizon_values(rallies: Sequence[Rally], horizon: int) -> tuple[FloatArray, FloatArray]:
    """Per stroke: its state vector and the mean feature row over the horizon.

    For stroke t of a rally with strokes 0..T-1 and terminal row T, the mean
    runs over rows t .. min(t + H - 1, T) (the paper's V with H_t). The
    window may reach the terminal row, so that the values near the end of a
    rally carry its outcome; with H = 1 it never does, and MMS then learns no
    weight for the terminal feature.
    """
    if horizon < 1:
        raise IRLError(f"horizon must be at least 1, got {horizon}")
    states, values = [], []
    for r in rallies:
        f = r.features
        c = np.vstack([np.zeros((1, f.shape[1])), np.cumsum(f, axis=0)])
        t = np.arange(r.strokes)
        end = np.minimum(t + horizon - 1, r.strokes) + 1  # exclusive
        values.append((c[end] - c[t]) / (end - t)[:, None])
        states.append(r.state_vectors)
    return np.vstack(states), np.vstack(values)


def nearest_neighbours(
    query: FloatArray, pool: FloatArray, k: int, scale: FloatArray, chunk: int = 512
) -> NDArray[np.int_]:
    """Indices (Q, k) of the k states of ``pool`` with the largest Gaussian kernel
    ``exp(-(s - s')^T Sigma^-1 (s - s'))`` to each query, ``Sigma = diag(scale)``."""
    k = min(k, pool.shape[0])
    inv = 1.0 / scale
    p = pool * np.sqrt(inv)
    p2 = np.sum(p * p, axis=1)
    out = np.empty((query.shape[0], k), dtype=int)
    for start in range(0, query.shape[0], chunk):
        q = query[start : start + chunk] * np.sqrt(inv)
        d2 = np.sum(q * q, axis=1)[:, None] + p2[None, :] - 2.0 * q @ p.T
        out[start : start + chunk] = np.argpartition(d2, k - 1, axis=1)[:, :k]
    return out


MmsNorm = Literal["l2", "covariance"]


def mms(
    expert: Sequence[Rally],
    nonexpert: Sequence[Rally],
    horizon: int = 3,
    k: int = 5,
    norm: MmsNorm = "l2",
    ridge: float = 0.1,
) -> FloatArray:
    """Maximum margin of state values (Algorithm 3); returns a unit-norm w.

    The state metric is the paper's Gaussian kernel with the data's standard
    deviation on the diagonal of Sigma, read literally:
    ``(s - s')^T diag(std)^-1 (s - s')``. Unlike a variance-scaled metric it
    depends on the units of the state (m, m/s, rad), which are fixed here.
    With D the summed differences between the expert's values and the
    neighbours' values:

    - ``norm="l2"`` (the paper): ``max w^T D - lambda ||w||_2`` over
      ``||w||_2 <= 1`` gives ``w = D / ||D||``. D estimates the shift of the
      mean features, about ``Cov(f) w_true``: features with a small spread
      (the nine cells) are under-weighted.
    - ``norm="covariance"`` (an extension): the margin term measured in the
      non-experts' feature covariance, ``lambda sqrt(w^T (C + r I) w)``,
      gives ``w ~ (C + r I)^-1 D``, which undoes that distortion; ``r`` is
      ``ridge`` times the mean feature variance.
    """
    s_e, v_e = horizon_values(expert, horizon)
    s_n, v_n = horizon_values(nonexpert, horizon)
    scale = np.vstack([s_e, s_n]).std(axis=0)
    scale = np.where(scale > 1e-12, scale, 1.0)
    nn = nearest_neighbours(s_e, s_n, k, scale)
    difference = (v_e - v_n[nn].mean(axis=1)).sum(axis=0)
    if norm == "covariance":
        c = np.cov(v_n.T) if v_n.shape[0] > 1 else np.zeros((v_n.shape[1],) * 2)
        r = ridge * max(float(np.mean(np.diag(c))), 1e-12)
        difference = np.linalg.solve(c + r * np.eye(c.shape[0]), difference)
    elif norm != "l2":
        raise IRLError(f"unknown MMS norm {norm!r} (expected l2 or covariance)")
    length = float(np.linalg.norm(difference))
    return difference / length if length > 0.0 else difference


# --- RE -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RelativeEntropyFit:
    """Result of :func:`relative_entropy_fit`.

    Attributes:
        weights: The learned w.
        converged: The ascent stopped because w stopped changing.
        iterations: Steps taken.
        unbounded: Features whose gradient still exceeds the L1 term at the end:
            the expert's count lies outside the non-expert rallies' range in
            these, so the objective keeps growing along them (raise ``l1``, or
            add non-expert data that covers them).
    """

    weights: FloatArray
    converged: bool
    iterations: int
    unbounded: tuple[str, ...]


def _minus_re_objective(
    w: FloatArray, f_e: FloatArray, f_n: FloatArray
) -> tuple[float, FloatArray]:
    """``ln sum_tau exp(w^T f_tau) - w^T f_e`` over the sample rallies ``f_n`` (RE's
    objective without its penalty, negated) and its gradient, in log space."""
    logits = f_n @ w
    top = float(logits.max())
    p = np.exp(logits - top)
    total = float(p.sum())
    p /= total
    return top + float(np.log(total)) - float(w @ f_e), p @ f_n - f_e


def relative_entropy_fit(
    expert: Sequence[Rally],
    nonexpert: Sequence[Rally],
    l1: float = 0.01,
    tol: float = 1e-9,
    max_iter: int = 20000,
) -> RelativeEntropyFit:
    """Relative-entropy IRL (Algorithm 4) with a uniform reference.

    Maximises ``w^T f_E - ln sum_tau exp(w^T f_tau) - l1 ||w||_1`` over the
    non-expert rallies tau (importance sampling with a uniform Q), the L1 term
    by splitting w into positive and negative parts, with L-BFGS-B. The
    trajectory weights are computed in log space; w is never renormalised
    during the ascent.
    """
    from strategy.features import FEATURE_NAMES

    if l1 < 0.0:
        raise IRLError(f"l1 must be non-negative, got {l1}")
    f_e = feature_counts(expert).mean(axis=0)
    f_n = feature_counts(nonexpert)
    from scipy.optimize import minimize

    def loss_and_gradient(w: FloatArray) -> tuple[float, FloatArray]:
        return _minus_re_objective(w, f_e, f_n)

    # The L1 term, split w = u - v with u, v >= 0, makes a smooth bound-constrained
    # problem that L-BFGS-B solves in a few hundred steps.
    m = f_e.shape[0]

    def split_objective(z: FloatArray) -> tuple[float, FloatArray]:
        loss, grad = loss_and_gradient(z[:m] - z[m:])
        return loss + l1 * float(z.sum()), np.concatenate([grad + l1, -grad + l1])

    result = minimize(
        split_objective,
        np.zeros(2 * m),
        jac=True,
        method="L-BFGS-B",
        bounds=[(0.0, None)] * (2 * m),
        options={"maxiter": max_iter, "ftol": 1e-15, "gtol": tol},
    )
    w = result.x[:m] - result.x[m:]
    iterations = int(result.nit)
    converged = bool(result.success)

    def gradient(w: FloatArray) -> FloatArray:
        return -loss_and_gradient(w)[1]

    g = gradient(w)
    unbounded = tuple(
        FEATURE_NAMES[i]
        for i in np.nonzero(np.abs(g) > l1 + 1e-3 * max(1.0, float(np.abs(f_e).max())))[0]
    )
    return RelativeEntropyFit(w, converged and not unbounded, iterations, unbounded)


RE_L2_GRID: tuple[float, ...] = tuple(float(x) for x in np.logspace(-5.0, 1.0, 13))
"""The L2 weights RE's default chooses from (on standardised feature counts)."""

RE_FOLDS = 5
"""The expert's rallies are split this many ways to choose the L2 weight."""


@dataclass(frozen=True)
class RegularisedFit:
    """Result of :func:`relative_entropy_l2`.

    Attributes:
        weights: The learned w (in the features' own units).
        l2: The L2 weight chosen (on standardised feature counts).
        held_out: The mean held-out log-likelihood of the expert's rallies for each
            weight of the grid (NaN for one not tried: past two that scored worse
            than the best so far, or when there are too few rallies to hold any out).
        folds: Parts the rallies were split into (0: none, the grid's middle taken).
        at_edge: The chosen weight is the grid's smallest or largest.
        converged: The final solve met its tolerance.
        iterations: Its steps.
    """

    weights: FloatArray
    l2: float
    held_out: tuple[float, ...]
    folds: int
    at_edge: bool
    converged: bool
    iterations: int


def _re_l2_solve(
    f_e: FloatArray, f_n: FloatArray, l2: float, start: FloatArray
) -> tuple[FloatArray, bool, int]:
    """Maximise ``w^T f_e - ln sum exp(f_n w) - l2/2 |w|^2`` (strictly concave: one
    maximum, always), with L-BFGS from ``start``."""
    from scipy.optimize import minimize

    def minus(w: FloatArray) -> tuple[float, FloatArray]:
        value, gradient = _minus_re_objective(w, f_e, f_n)
        return value + 0.5 * l2 * float(w @ w), gradient + l2 * w

    result = minimize(minus, start, jac=True, method="L-BFGS-B", options={"gtol": 1e-9})
    return result.x, bool(result.success), int(result.nit)


def _log_likelihood(w: FloatArray, held: FloatArray, sample: FloatArray) -> float:
    """Mean log-probability of each held-out expert rally under ``P(tau) ~ exp(w^T f)``
    over the sample rallies and itself: a proper probability, at most 1."""
    logits = sample @ w
    top = float(logits.max())
    own = held @ w
    high = np.maximum(own, top)
    total = np.exp(logits[None, :] - high[:, None]).sum(axis=1) + np.exp(own - high)
    return float((own - high - np.log(total)).mean())


def relative_entropy_l2(
    expert: Sequence[Rally],
    nonexpert: Sequence[Rally],
    grid: Sequence[float] = RE_L2_GRID,
    folds: int = RE_FOLDS,
) -> RegularisedFit:
    """Relative-entropy IRL as the paper's eq. 2 with an L2 term in place of the L1 one,
    on standardised feature counts, its weight chosen by held-out likelihood.

    Each rally's feature count is divided by the feature's spread over all rallies
    (a feature with none gets no weight), so one penalty weighs every feature
    alike; ``(l2 / 2) |w|^2`` keeps the objective bounded whatever the data (the
    L1 term needs a weight large enough to bound it, which can erase features
    the expert clearly prefers). The expert's and the non-experts' rallies are
    each split into ``folds`` parts; for each weight of ``grid`` and each part,
    w is fitted on the other parts of both, and the held-out expert rallies are
    scored by their log-probability among the held-out non-expert rallies (and
    themselves), so a weight that only fits the training background scores no
    better. The weight with the highest mean score wins (ties to the larger);
    then w is fitted on all. :attr:`RegularisedFit.at_edge` says when the winner
    is the grid's smallest or largest weight (the data asked for more, or less).
    """
    counts_e, counts_n = feature_counts(expert), feature_counts(nonexpert)
    spread = np.vstack([counts_e, counts_n]).std(axis=0)
    used = spread > 1e-12
    scale = np.where(used, spread, 1.0)
    z_e, z_n = (counts_e / scale)[:, used], (counts_n / scale)[:, used]
    k = min(folds, len(expert), len(nonexpert))
    order = sorted(grid, reverse=True)  # strongest first: each fit warm-starts the next
    scores = dict.fromkeys(order, float("nan"))  # NaN: not tried
    if k >= 2:
        part_e, part_n = np.arange(len(expert)) % k, np.arange(len(nonexpert)) % k
        splits = [
            (z_e[part_e != f].mean(axis=0), z_e[part_e == f], z_n[part_n != f], z_n[part_n == f])
            for f in range(k)
        ]
        starts = [np.zeros(z_e.shape[1]) for _ in range(k)]
        falling = 0
        for l2 in order:  # weaker and weaker; past the best, two worse ones end the search
            score = 0.0
            for f, (train_e, held_e, train_n, held_n) in enumerate(splits):
                starts[f], _, _ = _re_l2_solve(train_e, train_n, l2, starts[f])
                score += _log_likelihood(starts[f], held_e, held_n) / k
            scores[l2] = score
            falling = falling + 1 if score < max(scores[x] for x in order if x >= l2) else 0
            if falling == 2:
                break
        tried = [x for x in order if not np.isnan(scores[x])]
        best = max(tried, key=lambda l2: (scores[l2], l2))
    else:  # too few rallies to hold any out: the grid's middle
        best = order[len(order) // 2]
    w = np.zeros(z_e.shape[1])
    for l2 in (x for x in order if x >= best):
        w, converged, iterations = _re_l2_solve(z_e.mean(axis=0), z_n, l2, w)
    weights = np.zeros(counts_e.shape[1])
    weights[used] = w / scale[used]
    return RegularisedFit(
        weights=weights,
        l2=float(best),
        held_out=tuple(scores[x] for x in grid),
        folds=k if k >= 2 else 0,
        at_edge=k >= 2 and best in (min(grid), max(grid)),
        converged=converged,
        iterations=iterations,
    )


def smallest_bounded_l1(expert: Sequence[Rally], nonexpert: Sequence[Rally]) -> float:
    """The smallest L1 weight for which RE's objective has a maximum.

    The objective is bounded exactly when some distribution over the
    non-expert rallies matches the expert's mean feature count to within the
    L1 weight in every feature (the dual of eq. 2): the L1 weight must be at
    least ``min_P max_i |E_P[f_i] - f_E,i|``, a small linear programme.
    """
    from scipy.optimize import linprog

    f_e = feature_counts(expert).mean(axis=0)
    f_n = feature_counts(nonexpert)
    n, m = f_n.shape
    # Variables: p (n) and t; minimise t subject to |f_n^T p - f_e| <= t, sum p = 1, p >= 0.
    cost = np.zeros(n + 1)
    cost[-1] = 1.0
    a_ub = np.block([[f_n.T, -np.ones((m, 1))], [-f_n.T, -np.ones((m, 1))]])
    b_ub = np.concatenate([f_e, -f_e])
    a_eq = np.concatenate([np.ones(n), [0.0]])[None, :]
    result = linprog(
        cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=[1.0], bounds=(0, None), method="highs"
    )
    if not result.success:
        raise IRLError(f"could not bound the RE objective ({result.message})")
    return float(result.x[-1])


def relative_entropy(
    expert: Sequence[Rally],
    nonexpert: Sequence[Rally],
    l1: float = 0.01,
    tol: float = 1e-9,
    max_iter: int = 20000,
) -> FloatArray:
    """The weights of :func:`relative_entropy_fit` (see there)."""
    return relative_entropy_fit(expert, nonexpert, l1, tol, max_iter).weights


CONTRAST_TOLERANCE = 1e-9
"""Relative to the feature counts' scale: an expert whose mean feature counts are the
others' to within this cannot be told apart (:func:`learn` refuses)."""


def learn(
    rallies: Sequence[Rally],
    expert: str,
    method: Method,
    horizon: int = 3,
    k: int = 5,
    l1: float | None = None,
    mms_norm: MmsNorm = "l2",
) -> RewardWeights:
    """Learn reward weights from demonstrations with one of the three methods.

    For RE, ``l1=None`` (the default) is :func:`relative_entropy_l2`: an L2 term on
    standardised counts, its weight chosen by held-out likelihood; a number is
    the paper's L1 term with that weight (:func:`relative_entropy_fit`).

    Raises:
        IRLError: when nothing can be learned: no rallies of a subject other than
            the expert, mean feature counts that do not tell the expert apart,
            an RE objective without a maximum (it grows along some feature), or
            weights that are all zero.
    """
    split = split_expert(rallies, expert)
    if all(r.subject == expert for r in split.nonexpert):
        raise IRLError(
            f"nothing to contrast the expert with: no rallies of a subject other than "
            f"{expert!r} (the methods learn what the expert does that others do not)"
        )
    f_expert, f_others = feature_counts(split.expert), feature_counts(split.nonexpert)
    gap = float(np.abs(f_expert.mean(axis=0) - f_others.mean(axis=0)).max())
    scale = max(1.0, float(np.abs(f_expert).max()), float(np.abs(f_others).max()))
    if gap <= CONTRAST_TOLERANCE * scale:
        raise IRLError(
            "nothing tells the expert apart: its mean feature counts equal the others' "
            f"(to {gap:.1e}); what is learned would be rounding noise"
        )
    if method == "mmg":
        w = mmg(split.expert, split.nonexpert)
    elif method == "mms":
        w = mms(split.expert, split.nonexpert, horizon=horizon, k=k, norm=mms_norm)
    elif method == "re" and l1 is None:
        regularised = relative_entropy_l2(split.expert, split.nonexpert)
        w = regularised.weights
    elif method == "re":
        l1_min = smallest_bounded_l1(split.expert, split.nonexpert)
        fit = relative_entropy_fit(split.expert, split.nonexpert, l1=l1)
        if fit.unbounded:  # the objective grows without bound: there is no maximum
            named = ", ".join(fit.unbounded[:3])
            more = f" and {len(fit.unbounded) - 3} more" if len(fit.unbounded) > 3 else ""
            raise IRLError(
                f"RE has no maximum to make progress to: its objective still grows after "
                f"{fit.iterations} steps along {named}{more} (raise l1 or add data)"
            )
        w = fit.weights
    else:
        raise IRLError(f"unknown method {method!r} (expected one of {', '.join(METHODS)})")
    if not np.any(w):
        raise IRLError(
            f"{method.upper()} learned nothing: every weight is zero (the expert's features "
            "do not tell it apart from the others)"
        )
    params: dict[str, object] = {}
    if method == "mms":
        params = {"horizon": horizon, "k": k, "norm": mms_norm}
    if method == "re" and l1 is None:
        chosen = (
            f"{regularised.folds}-fold held-out likelihood"
            + (" (at the grid's edge)" if regularised.at_edge else "")
            if regularised.folds
            else "the grid's middle (too few rallies to hold any out)"
        )
        params = {
            "regularisation": f"l2 on standardised counts, its weight by {chosen}",
            "l2": regularised.l2,
            "converged": regularised.converged,
            "iterations": regularised.iterations,
        }
    elif method == "re":
        params = {
            "regularisation": "l1 (the paper's)",
            "l1": l1,
            "l1_bounding": round(l1_min, 6),
            "converged": fit.converged,
            "iterations": fit.iterations,
            "unbounded_features": " ".join(fit.unbounded),
        }
    return RewardWeights(
        w,
        {
            "method": method,
            "expert": expert,
            "expert_rallies": len(split.expert),
            "nonexpert_rallies": len(split.nonexpert),
            **params,
        },
    )
