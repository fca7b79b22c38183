"""The evaluation (``crawler-gym evaluate``): Wilson intervals, the --heights parser, the sweep files against a
hand-run count."""

import contextlib
import csv
import io
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import crawler_gym  # noqa: F401  (registers CrawlerStep-v0)
from crawler_gym.evaluation import cli as evaluate
from crawler_gym.evaluation.cli import parse_heights
from crawler_gym.evaluation.runner import Scenario, run_episodes, start_gaps
from crawler_gym.evaluation.statistics import height_at_rate, wilson_interval
from crawler_gym.policies import ConstantSpeedPolicy


# ------------------------------------------------------------------------------------------------- Wilson
@pytest.mark.parametrize(
    "k, n, lo, hi",
    [
        (0, 10, 0.0, 0.277533),
        (5, 10, 0.236593, 0.763407),
        (10, 10, 0.722467, 1.0),
        (1, 100, 0.001767, 0.054486),
        (81, 100, 0.722212, 0.874852),
    ],
)
def test_wilson_interval_reference_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=2e-6) and b == pytest.approx(hi, abs=2e-6)


def test_wilson_interval_properties():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    for n in (1, 7, 100, 1000):
        for k in range(0, n + 1, max(1, n // 7)):
            lo, hi = wilson_interval(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0
    # Wider at 99 % than at 95 %; narrower with more data.
    assert wilson_interval(30, 100, z=2.576)[0] < wilson_interval(30, 100)[0]
    assert np.diff(wilson_interval(300, 1000)) < np.diff(wilson_interval(30, 100))
    with pytest.raises(ValueError):
        wilson_interval(5, 4)
    with pytest.raises(ValueError):
        wilson_interval(-1, 4)


def test_height_at_rate_interpolates_the_first_fall_through_half():
    h = np.array([0.15, 0.16, 0.17, 0.18])
    assert height_at_rate(h, np.array([1.0, 1.0, 0.0, 0.0])) == pytest.approx(0.165)
    assert height_at_rate(h, np.array([1.0, 0.8, 0.2, 0.0])) == pytest.approx(0.165)
    assert height_at_rate(h, np.array([1.0, 0.5, 0.25, 0.0])) == pytest.approx(0.16 + 0.01 * 0.0 / 0.25)
    assert height_at_rate(h[::-1], np.array([0.0, 0.0, 1.0, 1.0])) == pytest.approx(0.165)  # any order
    assert height_at_rate(h, np.ones(4)) is None  # never falls below
    assert height_at_rate(h, np.zeros(4)) is None  # below from the start


# ------------------------------------------------------------------------------------------------ --heights
def test_parse_heights_good_specs():
    h = parse_heights("0.10:0.22:0.005")
    assert len(h) == 25 and h[0] == pytest.approx(0.10) and h[-1] == pytest.approx(0.22)
    assert np.allclose(np.diff(h), 0.005)
    assert parse_heights("0.163:0.163:0.01").tolist() == [0.163]
    assert parse_heights("0.15:0.17:0.015").tolist() == pytest.approx([0.15, 0.165])  # HI not on the grid


@pytest.mark.parametrize(
    "spec, why",
    [
        ("a:b:c", "not numbers"),
        ("0.1:0.2", "LO:HI:STEP"),
        ("0.1:0.2:0.01:4", "LO:HI:STEP"),
        ("0.2:0.1:0.01", "LO must be <= HI"),
        ("0.1:0.2:0", "STEP must be > 0"),
        ("0.1:0.2:-0.01", "STEP must be > 0"),
        ("0.1:0.5:0.1", "valid range"),
        ("0:0.1:0.05", "valid range"),
        ("-0.1:0.1:0.05", "valid range"),
        ("0.1:nan:0.01", "finite"),
    ],
)
def test_parse_heights_rejects_bad_specs(spec, why):
    with pytest.raises(ValueError) as err:
        parse_heights(spec)
    msg = str(err.value)
    assert "--heights" in msg and "LO:HI:STEP" in msg and why in msg


@pytest.mark.parametrize("spec", ["0.2:0.1:0.01", "x:0.2:0.01", "0.1:0.2:0"])
def test_cli_rejects_bad_heights(spec, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        evaluate.main(["--heights", spec, "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--heights" in err and "LO:HI:STEP" in err
    assert not (tmp_path / "success_vs_height.csv").exists()


def test_cli_rejects_bad_friction(capsys, tmp_path):
    with pytest.raises(SystemExit):
        evaluate.main(["--step-friction", "1.0,1.2", "--out", str(tmp_path)])  # mu_d > mu_s
    assert "--step-friction" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------- the sweep
def _hand_run(policy, options):
    """One episode through the single env, step by step (the reference for the batched evaluation)."""
    env = gym.make("CrawlerStep-v0")
    obs, _ = env.reset(seed=123, options=options)
    try:
        while True:
            act, _ = policy.predict(obs, deterministic=True)
            obs, _, term, trunc, info = env.step(act)
            if term or trunc:
                return bool(info["is_success"])
    finally:
        env.close()


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("evaluation")
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        summary = evaluate.main(
            [
                "--policy",
                "baseline",
                "--heights",
                "0.155:0.17:0.005",
                "--episodes",
                "6",
                "--out",
                str(out),
                "--num-envs",
                "10",
                "--friction-height",
                "0.16",
                "--friction-mu-d",
                "0.4:1.2:0.4",
                "--friction-episodes",
                "3",
                "--no-progress",
            ]
        )
    return out, summary, text.getvalue()


def _read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_sweep_files_and_columns(sweep):
    out, summary, _ = sweep
    for name in (
        "success_vs_height.csv",
        "success_vs_height.png",
        "summary.json",
        "episodes.csv",
        "success_vs_friction.csv",
        "success_vs_friction.png",
        "speed_profile.csv",
        "speed_profile.png",
    ):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    with open(out / "success_vs_height.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header == ["policy", "step_height_m", "episodes", "successes", "success_rate", "ci_low", "ci_high"]
    rows = _read(out / "success_vs_height.csv")
    assert [float(r["step_height_m"]) for r in rows] == pytest.approx([0.155, 0.16, 0.165, 0.17])
    for r in rows:
        k, n = int(r["successes"]), int(r["episodes"])
        assert n == 6 and float(r["success_rate"]) == pytest.approx(k / n, abs=1e-6)
        lo, hi = wilson_interval(k, n)
        assert float(r["ci_low"]) == pytest.approx(lo, abs=1e-5) and float(r["ci_high"]) == pytest.approx(hi, abs=1e-5)
    # The physics: the constant 0.12 m/s climbs 155-160 mm and fails 165-170 mm, whatever the start gap.
    assert [int(r["successes"]) for r in rows] == [6, 6, 0, 0]

    js = json.loads((out / "summary.json").read_text())
    assert js == json.loads(json.dumps(summary))
    base = js["policies"]["baseline"]
    assert 0.160 < base["height_50_m"] < 0.165
    assert [t["successes"] for t in base["table"]] == [6, 6, 0, 0]
    assert set(base["table"][0]) == {"step_height_m", "episodes", "successes", "success_rate", "ci_low", "ci_high"}
    assert js["paper_static_limit_m"] == 0.163

    fr = _read(out / "success_vs_friction.csv")
    assert [float(r["step_mu_d"]) for r in fr] == pytest.approx([0.4, 0.8, 1.2])
    assert all(float(r["step_mu_s"]) == pytest.approx(1.2 * float(r["step_mu_d"])) for r in fr)
    prof = _read(out / "speed_profile.csv")
    assert prof and {r["policy"] for r in prof} == {"baseline"}
    assert all(float(r["belt_command_m_s"]) == pytest.approx(0.12, abs=1e-6) for r in prof)
    assert max(abs(float(r["belt_speed_m_s"])) for r in prof) <= 0.12 + 1e-9


def test_sweep_agrees_with_a_hand_run_count(sweep):
    """Successes per height in the CSV = the episodes run one by one through gym.make with the same scenarios."""
    out, _, _ = sweep
    episodes = _read(out / "episodes.csv")
    table = {float(r["step_height_m"]): int(r["successes"]) for r in _read(out / "success_vs_height.csv")}
    pol = ConstantSpeedPolicy()
    for h in (0.16, 0.165):
        eps = [e for e in episodes if math.isclose(float(e["step_height_m"]), h)]
        assert len(eps) == 6
        hand = [
            _hand_run(
                pol,
                {
                    "step_height": h,
                    "start_gap": float(e["start_gap_m"]),
                    "step_friction": (1.44, 1.2),
                    "ground_friction": (0.6, 0.5),
                },
            )
            for e in eps
        ]
        assert [e["success"] == "True" for e in eps] == hand
        assert sum(hand) == table[h]


def test_start_gaps_are_shared_and_within_the_env_range():
    a, b = start_gaps(50, seed=3), start_gaps(50, seed=3)
    assert np.array_equal(a, b) and not np.array_equal(a, start_gaps(50, seed=4))
    assert a.min() >= 0.10 and a.max() <= 0.35


def test_printed_tables_sit_under_their_own_headers(sweep):
    """The friction table follows the friction header (not the height table again), and the 50 % height line
    reports the logistic fit with its interval."""
    _, summary, text = sweep
    lines = text.splitlines()
    i_f = next(i for i, ln in enumerate(lines) if ln.startswith("success vs step friction at 160 mm"))
    assert lines[i_f + 1].split()[:2] == ["step", "mu_d"]
    assert [float(ln.split()[0]) for ln in lines[i_f + 2 : i_f + 5]] == pytest.approx([0.4, 0.8, 1.2])
    i_h = next(i for i, ln in enumerate(lines) if ln.startswith("success vs step height (6 episodes"))
    assert lines[i_h + 1].split()[:2] == ["step", "[mm]"]
    assert [float(ln.split()[0]) for ln in lines[i_h + 2 : i_h + 6]] == pytest.approx([155, 160, 165, 170])
    h50 = summary["policies"]["baseline"]["height_50"]
    assert h50["bracketed"] and h50["separated"]  # the constant speed climbs 160 and fails 165 from every gap
    assert h50["ci_low_m"] == pytest.approx(0.160, abs=2e-5) and h50["ci_high_m"] == pytest.approx(0.165, abs=2e-5)
    assert "baseline: 162.5 mm (95 % CI 160.0-165.0 mm)" in text


# ----------------------------------------------------------------------------------------- loading policies
class _Echo:
    """A stand-in model whose action is the observation it was given (to see what SB3Policy feeds it)."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.asarray(obs).copy(), state


def test_frame_stack_matches_sb3_vecframestack():
    """SB3Policy's history = VecFrameStack's over the same env (oldest first, zeros before the first obs)."""
    from stable_baselines3.common.vec_env import VecFrameStack

    from crawler_gym.policies import SB3Policy
    from crawler_gym.sb3 import make_sb3_vec_env

    stacked = VecFrameStack(make_sb3_vec_env(2, seed=4), n_stack=3)
    raw = make_sb3_vec_env(2, seed=4)
    pol = SB3Policy(_Echo(), None, frame_stack=3)
    a = np.full((2, 1), 0.5, dtype=np.float32)
    want, got = stacked.reset(), pol.predict(raw.reset(), episode_start=np.ones(2, bool))[0]
    for _ in range(4):
        assert np.array_equal(want, got)
        want, got = stacked.step(a)[0], pol.predict(raw.step(a)[0], episode_start=np.zeros(2, bool))[0]
    assert np.array_equal(want, got) and want.shape == (2, 27)
    # A row that starts a new episode restarts its history.
    out = pol.predict(np.ones((2, 9), np.float32), episode_start=np.array([True, False]))[0]
    assert np.all(out[0, :18] == 0) and np.any(out[1, :18] != 0)


def test_load_policy_reads_algo_and_frame_stack_from_the_run_config(tmp_path):
    import yaml
    from sb3_contrib import RecurrentPPO

    from crawler_gym.policies import load_policy
    from crawler_gym.sb3 import make_sb3_vec_env

    run = tmp_path / "run"
    run.mkdir()
    RecurrentPPO(
        "MlpLstmPolicy", make_sb3_vec_env(1), n_steps=8, batch_size=8, policy_kwargs={"lstm_hidden_size": 8}
    ).save(run / "model.zip")
    (run / "config.yaml").write_text(yaml.safe_dump({"algo": "RecurrentPPO"}))
    pol = load_policy(run)
    assert type(pol.model).__name__ == "RecurrentPPO" and pol.frame_stack is None
    # The runner carries the LSTM state across steps: a short evaluation runs and ends every episode.
    res = run_episodes(pol, [Scenario(0.10, (1.44, 1.2), (0.6, 0.5), g) for g in (0.1, 0.2)], num_envs=2)
    assert set(res["outcome"]) <= {"success", "tipped", "backed_off", "diverged", "time_limit"}
    assert all(res["steps"] > 0)
    with pytest.raises(ValueError, match="algo must name"):
        load_policy(run, algo="NoSuchAlgo")


def test_gap_grid_replaces_random_gaps(tmp_path, capsys):
    summary = evaluate.main(
        [
            "--heights",
            "0.16:0.165:0.005",
            "--gaps",
            "0.10:0.30:0.1",
            "--no-friction-sweep",
            "--no-profile",
            "--no-progress",
            "--num-envs",
            "6",
            "--out",
            str(tmp_path),
        ]
    )
    eps = _read(tmp_path / "episodes.csv")
    assert sorted(float(e["start_gap_m"]) for e in eps) == pytest.approx([0.1, 0.1, 0.2, 0.2, 0.3, 0.3])
    assert summary["settings"]["episodes"] == 3 and summary["settings"]["start_gap"]["grid_m"] == pytest.approx(
        [0.1, 0.2, 0.3]
    )
    with pytest.raises(SystemExit):
        evaluate.main(["--gaps", "0.1:2:0.1", "--out", str(tmp_path / "x")])
    assert "--gaps" in capsys.readouterr().err


def test_refine_adds_heights_inside_a_one_cell_fall(tmp_path, capsys):
    """The constant speed falls from 100 % to 0 % inside 160-165 mm: one refinement round adds 161.25, 162.5 and
    163.75 mm (same gaps), and the interval shrinks to one of the new cells around the 162.4-162.7 mm threshold."""
    summary = evaluate.main(
        [
            "--heights",
            "0.155:0.17:0.005",
            "--episodes",
            "4",
            "--refine",
            "1",
            "--no-friction-sweep",
            "--no-profile",
            "--no-progress",
            "--num-envs",
            "12",
            "--out",
            str(tmp_path),
        ]
    )
    table = summary["policies"]["baseline"]["table"]
    assert [t["step_height_m"] for t in table] == pytest.approx([0.155, 0.16, 0.16125, 0.1625, 0.16375, 0.165, 0.17])
    h = summary["policies"]["baseline"]["height_50"]
    assert h["bracketed"] and h["ci_high_m"] - h["ci_low_m"] <= 0.00125 + 2e-5
    assert h["ci_low_m"] - 2e-5 <= 0.1625 <= h["ci_high_m"] + 2e-5
    assert len(_read(tmp_path / "episodes.csv")) == 7 * 4
    assert "refining the 50 % height at 161.25, 162.50, 163.75 mm" in capsys.readouterr().out


def test_run_episodes_returns_each_episodes_randomization_draws():
    """``draws=True``: the reset infos' draws per scenario, across batches; a draw fixed by a scenario's options
    comes back as fixed, and the nominal env has none."""
    scen = [Scenario(0.10, (1.44, 1.2), (0.6, 0.5), 0.1, {"mass_scale": 0.9} if i == 3 else {}) for i in range(5)]
    res = run_episodes(
        ConstantSpeedPolicy(0.3), scen, num_envs=2, env_id="CrawlerStepRandomized-v0", seed=4, draws=True
    )
    mass = res["draws"]["mass_scale"]
    assert mass.shape == (5,) and np.all((mass >= 0.8) & (mass <= 1.2)) and mass[3] == 0.9
    assert len(set(mass.round(12))) == 5  # every episode its own draw (three batches, seeds 4, 6, 8)
    again = run_episodes(
        ConstantSpeedPolicy(0.3), scen, num_envs=2, env_id="CrawlerStepRandomized-v0", seed=4, draws=True
    )
    np.testing.assert_array_equal(again["draws"]["mass_scale"], mass)
    nominal = run_episodes(ConstantSpeedPolicy(0.3), scen[:1], num_envs=1, draws=True)
    assert nominal["draws"] == {} and "draws" not in run_episodes(ConstantSpeedPolicy(0.3), scen[:1], num_envs=1)
