"""The numpy exports of the shipped policies (``crawler_gym.inference.NumpyPolicy``): each acts as SB3's ``predict``
behind the saved VecNormalize does, on real observations of its env; ``load_policy`` falls back to it without SB3 /
torch, and the default policy then still climbs; ``load_sb3`` gives SB3's own API the statistics it needs."""

from __future__ import annotations

import copy
import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from crawler_gym.inference import EXPORT_TOLERANCE, NumpyPolicy, export_path, max_action_difference
from crawler_gym.policies import MODELS_DIR, load_policy, shipped_model
from crawler_gym.policy_export import export_policy

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(d.name for d in MODELS_DIR.iterdir() if (d / "model.zip").is_file())
#: Top-level packages a plain install (``pip install .``) does not have.
TRAIN_EXTRA = ("torch", "stable_baselines3", "sb3_contrib")
#: The comparisons need the reference: SB3 (the train extra).
needs_sb3 = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None, reason="needs stable-baselines3 (the train extra)"
)


def blocking(*packages: str) -> str:
    """Python source that makes ``packages`` (and their submodules) fail to import, as if not installed."""
    return (
        "import sys\n"
        "class _NotInstalled:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        f"        if name.partition('.')[0] in {set(packages)!r}:\n"
        "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
        "sys.meta_path.insert(0, _NotInstalled())\n"
    )


def run_python(code: str, cwd: Path = ROOT, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


def _config(name: str) -> dict:
    return yaml.safe_load((MODELS_DIR / name / "config.yaml").read_text())


# ------------------------------------------------------------------------------------- the shipped exports
@pytest.mark.parametrize("name", SHIPPED)
def test_each_shipped_model_has_an_export_of_its_own_zip(name):
    zp = MODELS_DIR / name / "model.zip"
    npz = export_path(zp)
    # The student's 256 x 256 actor on a 25-frame stack is the largest export (about 0.5 MB of float32 weights).
    assert npz == MODELS_DIR / name / "model.npz" and npz.is_file() and npz.stat().st_size < 600_000
    pol = NumpyPolicy.load(npz)  # verify=True: the recorded SHA-256 of model.zip and vecnormalize.pkl match
    cfg = _config(name)
    h = pol.header
    assert h["algo"] == cfg["algo"] == "PPO" and h["frame_stack"] == (cfg.get("frame_stack") or 1)
    arch = cfg["policy_kwargs"]["net_arch"]["pi"]
    assert h["layer_sizes"] == [h["obs_dim"] * h["frame_stack"], *arch, 1]  # the input is the frame stack
    act = {"tanh": "Tanh", "relu": "ReLU"}[cfg["policy_kwargs"]["activation_fn"]]
    assert [a["name"] for a in h["activations"]] == [act] * len(arch) + ["Identity"]
    assert h["norm_obs"] and h["clip_obs"] == cfg["normalize"]["clip_obs"]
    assert np.all(pol.action_low == -1) and np.all(pol.action_high == 1)


_ROLLOUTS: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def rollout(name: str, steps: int = 300, num_envs: int = 4, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Observations ``(steps, num_envs, obs_dim)`` and episode starts of the model ``name`` acting (through SB3)
    on its training env and task distribution (the config's ``env_id`` and ``env_kwargs``)."""
    if name not in _ROLLOUTS:
        import crawler_gym  # noqa: F401  (registers the env ids)

        cfg = _config(name)
        pol = load_policy(MODELS_DIR / name, backend="sb3")
        env = gym.make_vec(cfg["env_id"], num_envs=num_envs, **cfg.get("env_kwargs", {}))
        obs, _ = env.reset(seed=seed)
        start = np.ones(num_envs, dtype=bool)
        seen, starts = [], []
        for _ in range(steps):
            seen.append(obs)
            starts.append(start)
            action, _ = pol.predict(obs, episode_start=start, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(action)
            start = np.asarray(terminated | truncated)
        env.close()
        _ROLLOUTS[name] = (np.array(seen, dtype=np.float32), np.array(starts))
    return _ROLLOUTS[name]


@needs_sb3
@pytest.mark.parametrize("name", SHIPPED)
def test_numpy_export_acts_as_sb3_on_env_rollouts(name):
    obs, starts = rollout(name)
    assert obs.shape[0] * obs.shape[1] >= 1000 and np.ptp(obs, axis=(0, 1)).max() > 0.1  # real, varied states
    sb3 = load_policy(MODELS_DIR / name, backend="sb3")
    npy = load_policy(MODELS_DIR / name, backend="numpy")
    assert type(npy) is NumpyPolicy
    diff = max_action_difference(sb3, npy, obs, starts)
    print(f"{name}: largest |numpy - SB3| action difference {diff:.3g} on {obs.shape[0] * obs.shape[1]} observations")
    assert diff <= EXPORT_TOLERANCE, diff
    # One observation at a time (no batch axis) gives the same (action_dim,) actions.
    for o in obs[:20, 0]:
        a, b = sb3.predict(o, deterministic=True)[0], npy.predict(o, deterministic=True)[0]
        assert a.shape == b.shape == (1,) and b.dtype == np.float32
        assert np.abs(a - b).max() <= EXPORT_TOLERANCE


@needs_sb3
def test_the_comparison_catches_a_changed_weight_or_statistic():
    """The helper the export is judged by reports a change far below what would alter the behaviour."""
    name = "ppo_crawler_step"
    obs, starts = rollout(name)
    good = load_policy(MODELS_DIR / name, backend="numpy")
    assert max_action_difference(good, copy.deepcopy(good), obs, starts) == 0.0
    for change in ("weight", "bias", "variance"):
        bad = copy.deepcopy(good)
        if change == "weight":
            bad.weights[1][3, 5] += 1e-3
        elif change == "bias":
            bad.biases[-1][0] += 1e-4
        else:
            assert bad.obs_var is not None
            bad.obs_var[0] *= 1.001
        diff = max_action_difference(good, bad, obs, starts)
        assert EXPORT_TOLERANCE < diff < 0.1, (change, diff)
    broken = copy.deepcopy(good)
    broken.weights[0][0, 0] = np.nan
    assert max_action_difference(good, broken, obs, starts) == float("inf")


# --------------------------------------------------------------------------- exporter on other architectures
def _custom_run(folder: Path, kind: str) -> None:
    """A run folder of an untrained PPO of another shape: ``stacked`` (ReLU 32-16 net behind VecNormalize with
    moved statistics and VecFrameStack(3)) or ``squashed`` (gSDE with squash_output, ELU, no VecNormalize). Its
    action layer is scaled up so that the actions span the bounds (an untrained one acts ~0.01)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    from crawler_gym.sb3 import make_sb3_vec_env

    folder.mkdir()
    if kind == "stacked":
        vn = VecNormalize(make_sb3_vec_env(2, seed=1), norm_reward=False, clip_obs=3.0)
        env = VecFrameStack(vn, n_stack=3)
        env.reset()
        rng = np.random.default_rng(0)
        for _ in range(40):  # statistics that are not the initial zeros / ones
            env.step(rng.uniform(-1, 1, (2, 1)).astype(np.float32))
        kwargs = {"net_arch": {"pi": [32, 16], "vf": [8]}, "activation_fn": torch.nn.ReLU}
        model = PPO("MlpPolicy", env, policy_kwargs=kwargs, seed=2, device="cpu")
        vn.save(str(folder / "vecnormalize.pkl"))
        (folder / "config.yaml").write_text(yaml.safe_dump({"algo": "PPO", "frame_stack": 3}))
    else:
        kwargs = {"net_arch": [16], "activation_fn": torch.nn.ELU, "squash_output": True}
        model = PPO("MlpPolicy", make_sb3_vec_env(2, seed=1), use_sde=True, policy_kwargs=kwargs, seed=2, device="cpu")
    with torch.no_grad():
        model.policy.action_net.weight.mul_(100.0)
    model.save(folder / "model.zip")


def _raw_rollout(policy, steps: int = 60) -> tuple[np.ndarray, np.ndarray]:
    from crawler_gym.sb3 import make_sb3_vec_env

    env = make_sb3_vec_env(2, seed=7)
    obs, start, seen, starts = env.reset(), np.ones(2, dtype=bool), [], []
    for _ in range(steps):
        seen.append(obs)
        starts.append(start)
        obs, _, start, _ = env.step(policy.predict(obs, episode_start=start, deterministic=True)[0])
    return np.array(seen, dtype=np.float32), np.array(starts)


@needs_sb3
@pytest.mark.parametrize("kind", ["stacked", "squashed"])
def test_export_of_a_frame_stacked_or_squashed_policy_acts_as_sb3(tmp_path, kind):
    run = tmp_path / kind
    _custom_run(run, kind)
    out, diff = export_policy(run)
    assert out == run / "model.npz" and diff <= EXPORT_TOLERANCE
    npy = load_policy(run, backend="numpy")
    if kind == "stacked":
        assert npy.frame_stack == 3 and npy.obs_dim == 9 and npy.header["clip_obs"] == 3.0
        assert [a["name"] for a in npy.header["activations"]] == ["ReLU", "ReLU", "Identity"]
    else:
        assert npy.frame_stack is None and npy.obs_mean is None and npy.unscale
        assert [a["name"] for a in npy.header["activations"]] == ["ELU", "Tanh"]
        with pytest.raises(ValueError, match="deterministic=True"):
            npy.predict(np.zeros(9, np.float32), deterministic=False)
    obs, starts = _raw_rollout(load_policy(run, backend="sb3"))
    actions = np.concatenate([npy.predict(o, episode_start=s)[0] for o, s in zip(obs, starts, strict=True)])
    assert np.ptp(actions) > 0.1  # actions that depend on the observations (differences of 1e-5 mean something)
    assert max_action_difference(load_policy(run, backend="sb3"), npy, obs, starts) <= EXPORT_TOLERANCE
    # With the wrong history depth the actions differ (the frame stack matters to the comparison).
    if kind == "stacked":
        other = NumpyPolicy.load(run / "model.npz")
        w = other.weights[0]
        other.weights[0] = w.reshape(w.shape[0], 3, 9)[:, ::-1].reshape(w.shape).copy()  # newest frame first
        assert max_action_difference(load_policy(run, backend="sb3"), other, obs, starts) > EXPORT_TOLERANCE


@needs_sb3
def test_stochastic_numpy_actions_are_clipped_gaussian_draws():
    """``deterministic=False`` draws N(mean, exp(log_std)) and clips it, as SB3's DiagGaussian and predict do: the
    share of draws at each bound is the Gaussian's mass beyond it; one seed gives the same draws."""
    import math

    pol = NumpyPolicy.load(export_path(shipped_model()))
    obs = np.tile(rollout("ppo_crawler_step")[0][50, :1], (20000, 1))
    pol.seed(0)
    draws = pol.predict(obs, deterministic=False)[0][:, 0]
    pol.seed(0)
    assert np.array_equal(pol.predict(obs, deterministic=False)[0][:, 0], draws)
    assert pol.log_std is not None
    mean, std = float(pol.forward(pol.normalize(obs[:1]))[0, 0]), float(np.exp(pol.log_std[0]))

    def phi(z: float) -> float:  # the standard normal CDF
        return 0.5 * (1 + math.erf(z / math.sqrt(2)))

    assert np.all(np.abs(draws) <= 1)
    assert np.mean(draws == -1) == pytest.approx(phi((-1 - mean) / std), abs=0.01)
    assert np.mean(draws == 1) == pytest.approx(1 - phi((1 - mean) / std), abs=0.01)
    inside = draws[np.abs(draws) < 1]
    assert len(inside) > 1000 and np.unique(inside).size > 1000


def test_a_stale_or_foreign_export_is_refused(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(MODELS_DIR / "ppo_crawler_step", run)
    NumpyPolicy.load(run / "model.npz")
    shutil.copy2(MODELS_DIR / "crawler_step_robust" / "model.zip", run / "model.zip")
    with pytest.raises(ValueError, match="exported from another model.zip"):
        load_policy(run, backend="numpy")
    shutil.copy2(MODELS_DIR / "ppo_crawler_step" / "model.zip", run / "model.zip")
    shutil.copy2(MODELS_DIR / "crawler_step_robust" / "vecnormalize.pkl", run / "vecnormalize.pkl")
    with pytest.raises(ValueError, match="other statistics"):
        load_policy(run, backend="numpy")
    with pytest.raises(ValueError, match="is an export of a PPO model, not SAC"):
        NumpyPolicy.load(MODELS_DIR / "ppo_crawler_step" / "model.npz", algo="SAC")
    with pytest.raises(ValueError, match="backend must be one of"):
        load_policy(run, backend="onnx")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------- the fallback without SB3
def test_load_policy_falls_back_to_numpy_when_sb3_does_not_import(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # `import stable_baselines3` raises ImportError
    pol = load_policy(shipped_model())
    assert type(pol) is NumpyPolicy and pol.header["algo"] == "PPO"
    # A model without an export has nothing to fall back to: one line naming the extra and the exporter.
    (tmp_path / "run").mkdir()
    shutil.copy2(shipped_model(), tmp_path / "run" / "model.zip")
    with pytest.raises(ValueError, match=r"needs stable-baselines3: pip install 'crawler_gym\[train\]'.*export_policy"):
        load_policy(tmp_path / "run")
    with pytest.raises(ValueError, match="needs stable-baselines3"):
        load_policy(shipped_model(), backend="sb3")


def test_without_the_train_extra_the_default_policy_still_climbs():
    """A fresh interpreter in which torch, SB3 and sb3-contrib cannot be imported: ``load_policy`` gives the
    numpy policy and it climbs the 170 mm step from a 0.2 m gap, as it does through SB3."""
    code = blocking(*TRAIN_EXTRA) + (
        "from crawler_gym.evaluation.runner import Scenario, run_episodes\n"
        "from crawler_gym.policies import load_policy, shipped_model\n"
        "from crawler_gym.protocol import PAPER_GROUND_FRICTION, PAPER_STEP_FRICTION\n"
        "pol = load_policy(shipped_model())\n"
        "scen = [Scenario(0.17, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, 0.2), "
        "Scenario(0.25, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, 0.2)]\n"
        "res = run_episodes(pol, scen, num_envs=2, seed=0)\n"
        "print(json.dumps([type(pol).__name__, list(res['outcome']), [m for m in sys.modules if 'torch' in m]]))\n"
    )
    res = run_python("import json\n" + code)
    assert res.returncode == 0, res.stderr
    kind, outcomes, torch_modules = json.loads(res.stdout.strip().splitlines()[-1])
    assert kind == "NumpyPolicy" and torch_modules == []
    assert outcomes[0] == "success" and outcomes[1] != "success", outcomes  # climbs 170 mm, not 250 mm (can fail)


# --------------------------------------------------------------------------------------------------- load_sb3
@needs_sb3
def test_load_sb3_gives_sb3_the_statistics_that_plain_ppo_load_lacks():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from crawler_gym.evaluation.runner import Scenario, run_episodes
    from crawler_gym.policies import load_sb3
    from crawler_gym.protocol import PAPER_GROUND_FRICTION, PAPER_STEP_FRICTION

    obs = rollout("ppo_crawler_step")[0][::10].reshape(-1, 9)
    model, vn = load_sb3(shipped_model())
    assert vn.training is False and vn.norm_reward is False
    ours = load_policy(shipped_model(), backend="sb3").predict(obs)[0]
    np.testing.assert_array_equal(model.predict(vn.normalize_obs(obs), deterministic=True)[0], ours)

    # Wrapping an env: SB3's loop on the wrapped env climbs where the bare PPO.load model on raw observations waits.
    options = {"step_height": 0.17, "step_friction": PAPER_STEP_FRICTION, "ground_friction": PAPER_GROUND_FRICTION}
    options["start_gap"] = 0.2
    model, venv = load_sb3(MODELS_DIR / "ppo_crawler_step", env=gym.make("CrawlerStep-v0"))
    assert isinstance(venv, VecNormalize) and not venv.training and not venv.norm_reward
    assert model.get_env() is venv
    venv.seed(0)
    venv.set_options(options)
    o = venv.reset()
    for _ in range(2000):
        o, _, done, info = venv.step(model.predict(o, deterministic=True)[0])
        if done[0]:
            break
    assert done[0] and info[0]["is_success"], info[0]
    bare = PPO.load(shipped_model(), device="cpu")
    res = run_episodes(bare, [Scenario(0.17, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, 0.2)], num_envs=1)
    assert res["outcome"][0] == "time_limit", res  # it waits in front of the step
