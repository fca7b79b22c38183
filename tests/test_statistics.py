"""crawler_gym.evaluation.statistics: logistic 50 %-success height, IQM and its stratified bootstrap, against
hand-computed cases."""

import math

import numpy as np
import pytest

from crawler_gym.evaluation.statistics import (
    CHI2_1_95,
    fit_height_50,
    iqm,
    iqm_interval,
    stratified_bootstrap,
)


def _profile_brute(h50, h, y):
    """max over a dense log grid of slopes (and s = 0) of the log likelihood: an independent reference."""
    slopes = np.concatenate([[0.0], np.logspace(0, 5, 2501)])[:, None]
    eta = slopes * (h50 - h[None, :])
    return float(np.max(np.where(y, -np.logaddexp(0, -eta), -np.logaddexp(0, eta)).sum(axis=1)))


# ------------------------------------------------------------------------------------------- logistic fit
def test_two_heights_give_the_saturated_fit():
    """With two heights the logistic passes through both observed rates: 8/10 at 160 mm and 2/10 at 170 mm give
    logit 0.8 = ln 4 = -logit 0.2, so h50 = 165 mm and s = 2 ln 4 / 0.01 m."""
    h = np.repeat([0.16, 0.17], 10)
    y = np.array([1] * 8 + [0] * 2 + [1] * 2 + [0] * 8, dtype=bool)
    r = fit_height_50(h, y)
    assert r.height_50_m == pytest.approx(0.165, abs=1e-5)
    assert r.slope_per_m == pytest.approx(2 * math.log(4) / 0.01, rel=1e-6)
    assert r.bracketed and not r.separated and r.side is None and r.episodes == 20


def test_profile_interval_bounds_are_where_the_likelihood_ratio_reaches_the_chi2_quantile():
    rng = np.random.default_rng(5)
    h = np.repeat(np.arange(0.160, 0.2001, 0.005), 40)
    y = rng.random(h.size) < 1 / (1 + np.exp(400 * (h - 0.181)))
    r = fit_height_50(h, y)
    assert r.bracketed and r.ci_low_m < r.height_50_m < r.ci_high_m
    best = _profile_brute(r.height_50_m, h, y)
    for bound, outward in ((r.ci_low_m, -1e-5), (r.ci_high_m, 1e-5)):
        assert 2 * (best - _profile_brute(bound, h, y)) <= CHI2_1_95 + 0.02
        assert 2 * (best - _profile_brute(bound + 3 * outward, h, y)) > CHI2_1_95 - 0.02
    # The estimate is the maximum of the profile (brute force over h50 agrees within the grid).
    grid = r.height_50_m + np.arange(-0.002, 0.00201, 0.0002)
    brute = grid[int(np.argmax([_profile_brute(g, h, y) for g in grid]))]
    assert r.height_50_m == pytest.approx(brute, abs=3e-4)


@pytest.mark.slow  # 120 fits of a Monte Carlo coverage estimate
def test_profile_interval_covers_the_truth_about_95_percent_of_the_time():
    rng = np.random.default_rng(11)
    h = np.repeat(np.arange(0.160, 0.2001, 0.005), 20)
    p = 1 / (1 + np.exp(300 * (h - 0.178)))
    hits = []
    for _ in range(120):
        r = fit_height_50(h, rng.random(h.size) < p)
        hits.append(r.bracketed and r.ci_low_m <= 0.178 <= r.ci_high_m)
    assert 0.88 <= np.mean(hits) <= 0.995  # binomial sd of the coverage over 120 draws: 2 %


def test_complete_separation_gives_the_gap():
    """A deterministic crawler (climbs up to 160 mm, fails from 165 mm on): the estimate is the middle of the gap
    and the interval the gap itself, the profile being flat (zero log likelihood) inside it."""
    h = np.repeat([0.155, 0.16, 0.165, 0.17], 6)
    r = fit_height_50(h, h < 0.1625)
    assert r.separated and r.bracketed
    assert r.height_50_m == pytest.approx(0.1625, abs=2e-5)
    assert r.ci_low_m == pytest.approx(0.160, abs=2e-5) and r.ci_high_m == pytest.approx(0.165, abs=2e-5)
    assert r.describe() == "162.5 mm (95 % CI 160.0-165.0 mm)"


@pytest.mark.parametrize(
    "succ, side, words",
    [
        ("all", "above", "stays at or above 50 % up to the highest tested height, 170.0 mm"),
        ("none", "below", "below 50 % from the lowest tested height, 160.0 mm"),
        ("half", "flat", "does not fall with step height"),
    ],
)
def test_not_bracketed_is_said_plainly(succ, side, words):
    h = np.repeat([0.16, 0.165, 0.17], 10)
    y = {"all": np.ones(30), "none": np.zeros(30), "half": np.tile([1, 0], 15)}[succ].astype(bool)
    r = fit_height_50(h, y)
    assert not r.bracketed and r.height_50_m is None and r.side == side
    assert r.describe().startswith("not bracketed") and words in r.describe()


def test_rates_still_high_at_the_top_leave_the_interval_open():
    """80 % at the highest height: the estimate lies above the tested heights -> not bracketed."""
    h = np.repeat([0.16, 0.17, 0.18], 10)
    y = np.array([1] * 10 + [1] * 9 + [0] + [1] * 8 + [0] * 2, dtype=bool)
    r = fit_height_50(h, y)
    assert not r.bracketed and r.ci_high_m is None and "not bracketed" in r.describe()


def test_fit_rejects_bad_input():
    with pytest.raises(ValueError, match="same length"):
        fit_height_50([0.1, 0.2], [True])
    with pytest.raises(ValueError, match="at least one"):
        fit_height_50([], [])
    with pytest.raises(ValueError, match="finite"):
        fit_height_50([0.1, np.nan], [True, False])


# ------------------------------------------------------------------------------------------------------ IQM
def test_iqm_hand_computed():
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)  # cut 2 each end: mean(3, 4, 5, 6)
    assert iqm([10, 0, 3, 4, 100]) == pytest.approx((3 + 4 + 10) / 3)  # cut int(1.25) = 1 each end
    assert iqm([[0.1, 0.9], [0.5, 0.7]]) == pytest.approx(0.6)  # runs x tasks flattened: mean(0.5, 0.7)
    assert iqm([2.0, 3.0]) == pytest.approx(2.5)  # n < 4: nothing cut
    with pytest.raises(ValueError):
        iqm([])


def test_iqm_matches_scipy_trim_mean():
    stats = pytest.importorskip("scipy.stats")
    x = np.random.default_rng(1).random((7, 3))
    assert iqm(x) == pytest.approx(stats.trim_mean(x, 0.25, axis=None))


def test_bootstrap_is_stratified_per_task():
    """scores (2 runs x 2 tasks) [[0, 0], [1, 1]]. Resampling each task's runs independently (rliable's
    stratified bootstrap) makes the number of ones among the 4 values Binomial(4, 1/2); the IQM (middle two of
    four) is 0.5 only for exactly two ones: P = 6/16. Resampling whole runs jointly would give P = 1/2."""
    boot = stratified_bootstrap(np.array([[0.0, 0.0], [1.0, 1.0]]), reps=40_000, seed=3)
    assert set(np.unique(boot)) <= {0.0, 0.5, 1.0}
    assert np.mean(boot == 0.5) == pytest.approx(6 / 16, abs=0.01)
    assert np.mean(boot == 0.0) == pytest.approx(5 / 16, abs=0.01)


def test_iqm_interval_percentiles_and_degenerate_cases():
    iq, lo, hi = iqm_interval(np.array([[0.0], [1.0]]), reps=20_000, seed=0)  # replicates 0, 0.5, 1 w.p. 1/4, 1/2, 1/4
    assert (iq, lo, hi) == (0.5, 0.0, 1.0)
    same = np.full((5, 3), 0.7)
    assert iqm_interval(same, reps=1000) == pytest.approx((0.7, 0.7, 0.7))
    # Five seeds of one task: the interval contains the IQM and lies within the data.
    x = np.array([[0.2], [0.5], [0.55], [0.6], [0.9]])
    iq, lo, hi = iqm_interval(x, reps=20_000)
    assert iq == pytest.approx((0.5 + 0.55 + 0.6) / 3) and 0.2 <= lo < iq < hi <= 0.9
    assert iqm_interval(x, reps=20_000, seed=0) == iqm_interval(x, reps=20_000, seed=0)  # reproducible
    with pytest.raises(ValueError):
        stratified_bootstrap(np.zeros((0, 2)))


def test_a_fall_inside_one_grid_cell_widens_the_interval_to_that_cell():
    """100 % at 175 mm, 7 % at 180 mm (the shipped policy on a 5 mm grid): one partial height leaves the slope
    unidentified, so the interval is the cell 175-180 mm (the profile alone would claim 177.9-180), and the line
    says that the grid limits the answer."""
    h = np.repeat([0.170, 0.175, 0.180, 0.185], 100)
    y = np.concatenate([np.ones(200), np.ones(7), np.zeros(93), np.zeros(100)]).astype(bool)
    r = fit_height_50(h, y)
    assert not r.resolved and r.bracketed and 0.175 < r.height_50_m < 0.180
    assert r.ci_low_m == pytest.approx(0.175) and r.ci_high_m == pytest.approx(0.180, abs=2e-5)
    assert "sharper than the height grid" in r.describe()
    # Two partial heights identify the slope: no widening, the profile interval stands.
    y2 = np.concatenate([np.ones(100), np.ones(80), np.zeros(20), np.ones(10), np.zeros(90), np.zeros(100)]).astype(
        bool
    )
    r2 = fit_height_50(h, y2)
    assert r2.resolved and 0.175 < r2.ci_low_m < r2.height_50_m < r2.ci_high_m < 0.180


# ------------------------------------------------------------------------------- multi-seed aggregation
def _fake_run(folder, steps, success, progress, summary=None, nested=True):
    import json

    (folder / "eval").mkdir(parents=True)
    np.savez(
        folder / "eval" / "evaluations.npz",
        timesteps=np.array(steps),
        results=np.zeros((len(steps), 4)),
        ep_lengths=np.ones((len(steps), 4)),
        successes=np.array(success, dtype=float),
    )
    (folder / "checkpoints").mkdir()
    prog = {str(k): ({"wall_time_s": v, "fingerprint": "x"} if nested else v) for k, v in progress.items()}
    (folder / "checkpoints" / "progress.json").write_text(json.dumps(prog))
    if summary:
        (folder / "training_summary.json").write_text(json.dumps(summary))


def test_learning_curve_reads_the_run_folder(tmp_path):
    from crawler_gym.evaluation.seeds import learning_curve

    _fake_run(
        tmp_path / "a",
        [100, 200, 300],
        [[0, 0, 0, 1], [0, 1, 1, 1], [1, 1, 1, 1]],
        {200: 20.0},
        {"num_timesteps": 400, "wall_time_s": 50.0},
    )
    c = learning_curve(tmp_path / "a")
    assert c["env_steps"].tolist() == [100, 200, 300]
    assert c["success"].tolist() == [0.25, 0.75, 1.0]
    assert c["wall_s"] == pytest.approx([10.0, 20.0, 35.0])  # (0, 0), (200, 20 s), (400, 50 s) interpolated
    _fake_run(tmp_path / "b", [100], [[1, 1, 0, 0]], {100: 7.0}, nested=False)  # the older {steps: seconds} form
    assert learning_curve(tmp_path / "b")["wall_s"] == pytest.approx([7.0])
    assert len(learning_curve(tmp_path / "none")["env_steps"]) == 0


def test_seeds_command_aggregates_runs(tmp_path):
    """Two 'seeds' of the constant-speed baseline (identical by construction) and one of the shipped policy in a
    fake run folder: per-run metrics, IQM with a degenerate interval for identical runs, the learning-curve PNG."""
    import csv
    import shutil

    from crawler_gym.evaluation import seeds
    from crawler_gym.policies import shipped_model

    run = tmp_path / "ppo_s0"
    shutil.copytree(shipped_model().parent, run)
    _fake_run(run, [1000, 2000], [[0, 1], [1, 1]], {1000: 5.0}, {"num_timesteps": 2000, "wall_time_s": 9.0})
    out = tmp_path / "out"
    summary = seeds.main(
        [
            "--group",
            "const=baseline,baseline",
            "--group",
            f"ppo={run}",
            "--heights",
            "0.155:0.17:0.005",
            "--success-heights",
            "0.165",
            "--gaps",
            "0.10:0.30:0.1",
            "--reps",
            "2000",
            "--num-envs",
            "16",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    for name in ("seeds.csv", "aggregate.csv", "seeds.json", "learning_curves.png"):
        assert (out / name).is_file(), name
    with open(out / "aggregate.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(seeds.AGGREGATE_COLUMNS)
    const = {r["metric"]: r for r in rows if r["group"] == "const"}
    assert float(const["height_50_m"]["iqm"]) == pytest.approx(0.1625, abs=1e-4)
    assert float(const["height_50_m"]["ci_low"]) == float(const["height_50_m"]["ci_high"])  # identical seeds
    assert float(const["success_165mm"]["iqm"]) == 0.0
    ppo = summary["runs"]["ppo"][str(run)]
    assert ppo["success_165mm"] == 1.0  # the shipped policy climbs 165 mm from every gap
