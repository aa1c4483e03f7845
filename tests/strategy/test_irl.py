"""The three IRL methods against ground truth, and the LOSO evaluation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import spearmanr

from strategy.demos import Rally, rallies_of
from strategy.evaluation import COOPERATIVE, format_tables, leave_one_subject_out
from strategy.features import N_FEATURES, NON_TERMINAL, features
from strategy.irl import (
    METHODS,
    RE_L2_GRID,
    IRLError,
    feature_counts,
    learn,
    mmg,
    mms,
    nearest_neighbours,
    relative_entropy,
    relative_entropy_fit,
    relative_entropy_l2,
    smallest_bounded_l1,
    split_expert,
)
from strategy.synthetic import (
    SyntheticPlayer,
    expert_weights,
    hitting_points,
    paper_like_players,
    random_candidates,
    random_states,
    synthesise,
)
from strategy.weights import RewardWeights

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def ground_truth() -> tuple[list[Rally], np.ndarray, np.ndarray]:
    """About 3000 strokes: a Boltzmann expert (T = 0.75) and six near-random players
    (random weights at T = 100); plus held-out state-action pairs and their true reward."""
    rng = np.random.default_rng(1)
    expert = SyntheticPlayer("Expert", expert_weights(), 0.75)
    others = [
        SyntheticPlayer(f"N{i}", RewardWeights(rng.normal(0, 1, N_FEATURES)), 100.0)
        for i in range(6)
    ]
    d_e = synthesise([expert], expert, 1000, rng, conditions=("competitive",))
    d_n = synthesise(others, expert, 330, rng, conditions=("competitive",))
    assert 2900 <= len(d_e) + len(d_n) <= 3100
    states = random_states(3000, rng)
    actions = random_candidates(hitting_points(states), 1, rng)
    f = features(states, actions)[:, NON_TERMINAL]
    return rallies_of(d_e) + rallies_of(d_n), f, f @ expert.weights.vector[NON_TERMINAL]


def correlation(w: RewardWeights, f: np.ndarray, truth: np.ndarray) -> float:
    return float(np.corrcoef(f @ w.vector[NON_TERMINAL], truth)[0, 1])


def test_re_recovers_the_true_reward(ground_truth) -> None:  # type: ignore[no-untyped-def]
    rallies, f, truth = ground_truth
    assert correlation(learn(rallies, "Expert", "re"), f, truth) >= 0.9


@pytest.mark.parametrize("horizon", [1, 3])
@pytest.mark.parametrize("norm", ["l2", "covariance"])
def test_mms_recovers_the_true_reward(ground_truth, horizon: int, norm: str) -> None:  # type: ignore[no-untyped-def]
    rallies, f, truth = ground_truth
    w = learn(rallies, "Expert", "mms", horizon=horizon, mms_norm=norm)  # type: ignore[arg-type]
    assert correlation(w, f, truth) >= 0.8


def test_covariance_norm_undoes_the_spread_distortion(ground_truth) -> None:  # type: ignore[no-untyped-def]
    # The paper's l2 margin returns D / |D|, about Cov(f) w_true: distorted by the
    # features' unequal spreads; the covariance norm removes that (0.87 -> 0.95 here).
    rallies, f, truth = ground_truth
    paper = correlation(learn(rallies, "Expert", "mms", horizon=1), f, truth)
    whitened = correlation(
        learn(rallies, "Expert", "mms", horizon=1, mms_norm="covariance"), f, truth
    )
    assert paper < whitened


def test_mms_maximiser_is_the_normalised_summed_difference(rng: np.random.Generator) -> None:
    players, expert = paper_like_players(rng)
    split = split_expert(rallies_of(synthesise(players, expert, 40, rng)), "Expert")
    h, k = 2, 3
    w = mms(split.expert, split.nonexpert, horizon=h, k=k)

    # Algorithm 3 by brute force, with plain loops: values over the horizon, k nearest
    # neighbours under the kernel exp(-(s - s')^T diag(std)^-1 (s - s')).
    def values(rallies):  # type: ignore[no-untyped-def]
        out = []
        for r in rallies:
            for t in range(r.strokes):
                end = min(t + h - 1, r.strokes)
                out.append((r.state_vectors[t], r.features[t : end + 1].mean(axis=0)))
        return out

    ve, vn = values(split.expert), values(split.nonexpert)
    std = np.array([s for s, _ in ve + vn]).std(axis=0)
    std[std == 0] = 1.0
    d = np.zeros(N_FEATURES)
    for s, v in ve:
        kernel = [np.exp(-np.sum((s - s2) ** 2 / std)) for s2, _ in vn]
        nearest = np.argsort(kernel)[::-1][:k]
        d += v - np.mean([vn[j][1] for j in nearest], axis=0)
    assert np.allclose(w, d / np.linalg.norm(d), atol=1e-9)
    # The objective w^T D - lambda |w| over |w| <= 1 is highest there (lambda < |D|).
    lam = 0.5 * np.linalg.norm(d)
    best = w @ d - lam
    for _ in range(100):
        u = rng.normal(size=N_FEATURES) * rng.uniform(0, 1)
        u /= max(1.0, np.linalg.norm(u))
        assert u @ d - lam * np.linalg.norm(u) <= best + 1e-12


def test_nearest_neighbours_use_the_scaled_metric() -> None:
    pool = np.array([[1.0, 0.0], [0.0, 5.0]])
    query = np.array([[0.3, 0.0]])
    # Unscaled, (1, 0) is nearer; with the second coordinate's scale 100, (0, 5) is.
    assert nearest_neighbours(query, pool, 1, np.array([1.0, 1.0]))[0, 0] == 0
    assert nearest_neighbours(query, pool, 1, np.array([1.0, 100.0]))[0, 0] == 1


def test_mmg_ranks_the_expert_above_every_player(rng: np.random.Generator) -> None:
    players, expert = paper_like_players(rng)
    rallies = rallies_of(synthesise(players, expert, 150, rng))
    w = learn(rallies, "Expert", "mmg").vector
    # MMG's own criterion, the game value w^T f^pi: every player's games (the expert's
    # competitive one included) ranked by it; MMG is fitted to put the expert first.
    by_player: dict[str, list[Rally]] = {}
    for r in rallies:
        if r.condition == "competitive":
            by_player.setdefault(r.subject, []).append(r)
    value = {name: float(feature_counts(rs).mean(axis=0) @ w) for name, rs in by_player.items()}
    assert max(value, key=lambda k: value[k]) == "Expert", value
    assert all(value["Expert"] - v > 0.0 for k, v in value.items() if k != "Expert")


def test_mmg_is_the_max_margin_direction(rng: np.random.Generator) -> None:
    players, expert = paper_like_players(rng)
    split = split_expert(rallies_of(synthesise(players, expert, 60, rng)), "Expert")
    w = mmg(split.expert, split.nonexpert)
    f_e = feature_counts(split.expert).mean(axis=0)
    games: dict[tuple[str, str, int], list[Rally]] = {}
    for r in split.nonexpert:
        games.setdefault((r.subject, r.condition, r.game), []).append(r)
    for g in games.values():
        f_i = feature_counts(g).mean(axis=0)
        # Every policy lies on the far side of the separating plane through f_bar
        # (up to the projection algorithm's slow convergence).
        assert w @ (f_e - f_i) >= (1.0 - 2e-3) * (w @ w)


def test_re_optimum_satisfies_its_optimality_conditions(ground_truth) -> None:  # type: ignore[no-untyped-def]
    rallies, _, _ = ground_truth
    split = split_expert(rallies, "Expert")
    l1 = 0.05
    w = relative_entropy(split.expert, split.nonexpert, l1=l1)
    f_e = feature_counts(split.expert).mean(axis=0)
    f_n = feature_counts(split.nonexpert)
    logits = f_n @ w
    p = np.exp(logits - logits.max())
    p /= p.sum()
    gradient = f_e - p @ f_n
    active = np.abs(w) > 1e-9
    assert np.allclose(gradient[active], l1 * np.sign(w[active]), atol=2e-3)
    assert np.all(np.abs(gradient[~active]) <= l1 + 2e-3)


def test_loso_orders_players_by_distance_from_the_expert() -> None:
    rng = np.random.default_rng(5)
    ew = expert_weights()
    expert = SyntheticPlayer("Expert", ew, 0.3)
    direction = rng.normal(0, 1, N_FEATURES)
    direction *= np.linalg.norm(ew.vector) / np.linalg.norm(direction)
    blends = (0.2, 0.4, 0.6, 0.8, 1.0)  # true distance from the expert grows with the blend
    players = [
        SyntheticPlayer(f"P{i}", RewardWeights((1 - b) * ew.vector + b * direction), 0.3)
        for i, b in enumerate(blends)
    ]
    demos = synthesise(
        [*players, expert], expert, 200, rng, conditions=("cooperative", "competitive")
    )
    result = leave_one_subject_out(rallies_of(demos), "Expert", np.random.default_rng(0))
    assert result.units == ("P0", "P1", "P2", "P3", "P4", COOPERATIVE)
    for method, row in result.table1.items():
        values = [row[f"P{i}"] for i in range(5)]
        rho = spearmanr(values, range(5)).statistic
        assert rho >= (0.8 if method == "mmg" else 1.0 - 1e-9), (method, values)
    assert set(result.table2["horizon"]) == {1, 2, 3}
    assert set(result.table2["before_terminal"]) == {2, 3}
    text = format_tables(result)
    assert "Table 1" in text and "Table 2" in text and "P4" in text


def test_expert_must_exist_and_have_enough_rallies(rng: np.random.Generator) -> None:
    players, expert = paper_like_players(rng)
    rallies = rallies_of(synthesise(players, expert, 30, rng))
    with pytest.raises(IRLError, match="no competitive rallies of expert 'Nobody'"):
        learn(rallies, "Nobody", "re")
    with pytest.raises(IRLError, match="need more than"):
        leave_one_subject_out(rallies, "Expert", rng, held_out=500)


def test_re_stays_bounded_when_the_expert_does_what_nobody_else_does() -> None:
    # The expert smashes (feature 14) in every stroke; no non-expert ever does.
    rng = np.random.default_rng(0)

    def rally(subject: str, condition: str, smash: float) -> Rally:
        f = rng.uniform(0.0, 1.0, (3, N_FEATURES))
        f[:, 14] = smash
        f[:, -1] = 0.0
        terminal = np.zeros((1, N_FEATURES))
        terminal[0, -1] = 1.0
        return Rally(
            subject, condition, 0, True, np.vstack([f, terminal]), rng.normal(size=(3, 16))
        )

    rallies = [rally("E", "competitive", 1.0) for _ in range(20)]
    rallies += [rally(f"N{i % 4}", "competitive", 0.0) for i in range(80)]
    split = split_expert(rallies, "E")
    bound = smallest_bounded_l1(split.expert, split.nonexpert)
    assert bound == pytest.approx(3.0, rel=1e-6)  # three strokes of 1.0 against none
    loose = relative_entropy_fit(split.expert, split.nonexpert, l1=0.01, max_iter=3000)
    assert not loose.converged and "smash" in loose.unbounded
    bounded = relative_entropy_fit(split.expert, split.nonexpert, l1=1.5 * bound)
    assert bounded.converged and np.all(np.isfinite(bounded.weights))
    # That L1 weight is large enough to zero every weight here: learn says it learned
    # nothing rather than hand out an all-zero weight file.
    assert not np.any(bounded.weights)
    with pytest.raises(IRLError, match="RE learned nothing: every weight is zero"):
        learn(rallies, "E", "re", l1=1.5 * bound)
    # The default, an L2 term on standardised counts, is bounded whatever the data and
    # keeps what the expert clearly does: smash gets the largest weight.
    w = learn(rallies, "E", "re")
    assert w.metadata["converged"] and np.all(np.isfinite(w.vector))
    assert int(np.argmax(np.abs(w.vector))) == 14
    with pytest.raises(
        IRLError, match=r"RE has no maximum to make progress to: .* steps along .*\(raise l1"
    ):
        learn(rallies, "E", "re", l1=0.01)  # too small to bound it: no maximum to find


@pytest.mark.parametrize(
    ("cell", "paper_erases_it"), [("cell_short_forehand", True), ("cell_long_middle", False)]
)
def test_every_method_finds_the_one_cell_an_expert_rewards(
    cell: str, paper_erases_it: bool
) -> None:
    # The expert rewards one cell alone (synth-demos --expert-cell); the paper's L1 RE
    # with its bounding rule gave all nine cells exactly zero on such data.
    from strategy.features import CELL_NAMES

    rng = np.random.default_rng(0)
    players, expert = paper_like_players(rng, expert_cell=cell)
    rallies = rallies_of(synthesise(players, expert, 143, rng))
    for method in METHODS:
        w = learn(rallies, "Expert", method).as_dict()
        best = max(CELL_NAMES, key=lambda c: w[c])
        assert best == cell, (method, best)
    split = split_expert(rallies, "Expert")
    paper = learn(
        rallies, "Expert", "re", l1=1.5 * smallest_bounded_l1(split.expert, split.nonexpert)
    )
    assert any(paper.as_dict()[c] for c in CELL_NAMES) != paper_erases_it


def test_re_chooses_its_l2_weight_inside_the_grid_by_held_out_likelihood() -> None:
    rng = np.random.default_rng(0)
    players, expert = paper_like_players(rng, expert_cell="cell_mid_backhand")
    split = split_expert(rallies_of(synthesise(players, expert, 143, rng)), "Expert")
    fit = relative_entropy_l2(split.expert, split.nonexpert)
    assert RE_L2_GRID[0] < fit.l2 < RE_L2_GRID[-1] and not fit.at_edge  # a real choice
    # On the shipped simulated experiment too: the held-out score has an interior best.
    from strategy.demos import load_demonstrations

    shipped = split_expert(rallies_of(load_demonstrations("sim/data/sim_experiment")), "Expert")
    assert not relative_entropy_l2(shipped.expert, shipped.nonexpert).at_edge


def test_re_with_one_expert_rally_takes_the_grids_middle_and_says_so() -> None:
    rng = np.random.default_rng(1)
    players, expert = paper_like_players(rng)
    split = split_expert(rallies_of(synthesise(players, expert, 30, rng)), "Expert")
    fit = relative_entropy_l2(split.expert[:1], split.nonexpert)
    assert fit.folds == 0 and fit.l2 == sorted(RE_L2_GRID)[len(RE_L2_GRID) // 2]
    assert all(np.isnan(fit.held_out)) and np.all(np.isfinite(fit.weights))
