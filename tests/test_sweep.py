"""training.sweep: the trial plan (no Ray), and on an embedded local Ray two tiny trials, a sweep killed during its
second trial, a restart that skips the finished trial and resumes the killed one, and a restart that skips both."""

import contextlib
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml

from crawler_gym.training import sweep, train

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "ppo_smoke.yaml"


def _sweep_file(tmp_path, stem="sweep_test", **extra) -> Path:
    spec = {
        "configs": [str(SMOKE)],
        "seeds": [0, 1],
        "num_cpus": 1,
        "max_concurrent_trials": 1,
        "overrides": {
            "total_timesteps": 2048,
            "eval.eval_freq": 1024,
            "eval.n_eval_episodes": 4,
            "checkpoint.save_freq": 512,
        },
        **extra,
    }
    path = tmp_path / f"{stem}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def test_the_plan_is_seeds_x_configs_x_grid_with_names_from_the_config(tmp_path):
    path = _sweep_file(tmp_path, grid={"gamma": [0.99, 0.995]})
    sw = sweep.load_sweep(path, tmp_path / "out")
    names = [t["name"] for t in sw["trials"]]
    assert names == [
        "ppo_smoke_s0_gamma=0.99",
        "ppo_smoke_s0_gamma=0.995",
        "ppo_smoke_s1_gamma=0.99",
        "ppo_smoke_s1_gamma=0.995",
    ]
    assert sw["dir"] == str((tmp_path / "out" / "sweep_test").resolve())
    assert [t["out"] for t in sw["trials"]] == [str(Path(sw["dir"]) / "runs" / n) for n in names]
    assert sweep.load_sweep(path, tmp_path / "out")["fingerprint"] == sw["fingerprint"]  # deterministic
    assert len({t["fingerprint"] for t in sw["trials"]}) == 4
    cfg = train.load_config(SMOKE, sw["trials"][1]["overrides"])
    assert cfg["gamma"] == 0.995 and cfg["seed"] == 0 and cfg["total_timesteps"] == 2048
    committed = sweep.load_sweep(ROOT / "configs" / "sweep_smoke.yaml", tmp_path)
    assert [(t["name"], t["algo"]) for t in committed["trials"]] == [("ppo_smoke_s0", "PPO"), ("sac_smoke_s0", "SAC")]
    assert len(sweep.load_sweep(ROOT / "configs" / "sweep_algos.yaml", tmp_path)["trials"]) == 15


def test_algos_cross_the_configs(tmp_path):
    path = _sweep_file(tmp_path, algos=["ppo", "RecurrentPPO"], seeds=[3])
    trials = sweep.load_sweep(path, tmp_path / "out")["trials"]
    assert [(t["name"], t["algo"]) for t in trials] == [
        ("ppo_smoke_PPO_s3", "PPO"),
        ("ppo_smoke_RecurrentPPO_s3", "RecurrentPPO"),
    ]
    lstm = train.load_config(SMOKE, trials[1]["overrides"])
    assert lstm["policy"] == "MlpLstmPolicy" and lstm["n_steps"] == train.load_config(SMOKE)["n_steps"]
    # SAC's hyperparameters under PPO: refused up front, naming the trial and the key.
    bad = _sweep_file(tmp_path, "bad", configs=[str(ROOT / "configs" / "sac_smoke.yaml")], algos=["PPO"])
    with pytest.raises(ValueError, match=r"sac_smoke_PPO seed 0.*buffer_size"):
        sweep.load_sweep(bad, tmp_path / "out")


def test_a_bad_sweep_is_one_line_before_ray_starts(tmp_path, capsys):
    cases = [
        (_sweep_file(tmp_path, "a", seedz=[0]), "seedz"),
        (_sweep_file(tmp_path, "b", overrides={"env_kwargs.step_heigth_range": [0.1, 0.2]}), "step_heigth_range"),
        (_sweep_file(tmp_path, "c", grid={"gamma": 0.99}), "grid.gamma"),
        (_sweep_file(tmp_path, "d", seeds=[0, 0]), "seeds"),
        (_sweep_file(tmp_path, "e", configs=["nope.yaml"]), "nope.yaml"),
        (_sweep_file(tmp_path, "f", algos=["DQN"]), "DQN"),
    ]
    for path, key in cases:
        capsys.readouterr()
        with pytest.raises(SystemExit) as exc:
            sweep.main(["--config", str(path), "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err.strip()
        assert exc.value.code == 2 and len(err.splitlines()) == 1 and key in err, err
    assert not (tmp_path / "out").exists()


def _rows(sweep_dir: Path) -> list[dict]:
    with open(sweep_dir / "results.csv") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow  # Ray: a local cluster or trials in it
def test_sweep_smoke_kill_and_restart(tmp_path):
    pytest.importorskip("ray.tune", reason="Ray Tune is not installed (pip install 'crawler_gym[sweep]')")
    t_ray = time.perf_counter()
    path = _sweep_file(tmp_path)
    out = tmp_path / "sweeps"
    sw = sweep.load_sweep(path, out)
    run_a, run_b = (Path(t["out"]) for t in sw["trials"])

    # 1. The sweep in its own process, killed (with its embedded Ray) once trial 2 has a checkpoint.
    cmd = [sys.executable, "-m", "training.sweep", "--config", str(path), "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while not ((train.run_status(run_a) or {}).get("status") == "complete" and train.find_checkpoints(run_b)):
            assert proc.poll() is None, proc.stderr.read().decode()[-3000:]
            assert time.monotonic() < deadline, "trial 2 made no checkpoint within 90 s"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    t_killed = time.perf_counter()
    assert train.run_status(run_b)["status"] == "running" and not (run_b / "model.zip").exists()
    finished_a = {p: p.stat().st_mtime_ns for p in run_a.rglob("*") if p.is_file()}

    # 2. The same command again: trial 1 is skipped (nothing of it rewritten), trial 2 resumes from its checkpoint.
    # (Both restarts share one embedded Ray started here; run_sweep uses a Ray that is already up and leaves it.)
    import ray

    ray.init(address="local", num_cpus=2, num_gpus=0, include_dashboard=False, log_to_driver=False)
    try:
        _restarts(path, out, sw, run_a, run_b, finished_a, t_ray, t_killed)
    finally:
        ray.shutdown()


def _restarts(path, out, sw, run_a, run_b, finished_a, t_ray, t_killed):
    rows = sweep.main(["--config", str(path), "--out", str(out), "--quiet"])
    t_restarted = time.perf_counter()
    assert [(r["trial"], r["session"], r["status"], r["num_timesteps"]) for r in rows] == [
        ("ppo_smoke_s0", "skipped", "complete", 2048),
        ("ppo_smoke_s1", "trained", "complete", 2048),
    ]
    assert {p: p.stat().st_mtime_ns for p in run_a.rglob("*") if p.is_file()} == finished_a
    summary_b = json.loads((run_b / "training_summary.json").read_text())
    assert summary_b["resumed_from_steps"] is not None and summary_b["resumed_from_steps"] > 0
    csv_rows = _rows(Path(sw["dir"]))
    assert [r["trial"] for r in csv_rows] == ["ppo_smoke_s0", "ppo_smoke_s1"]
    assert all(r["status"] == "complete" and r["eval_success_rate"] != "" for r in csv_rows)

    # The resumed trial reported to Tune after its evaluation(s) (eval_freq 1024 of 2048 steps) and at its end.
    results = []
    for f in Path(sw["dir"]).glob("tune-*/ppo_smoke_s1/result.json"):
        for line in f.read_text().splitlines():
            with contextlib.suppress(json.JSONDecodeError):  # the line Tune was writing when it was killed
                results.append(json.loads(line))
    assert {r["num_timesteps"] for r in results if not r["trial_done"]} >= {2048}
    assert [r["num_timesteps"] for r in results if r["trial_done"]] == [2048]

    # 3. Once more: Tune restores the finished experiment, nothing trains, the table is the same.
    before = {p: p.stat().st_mtime_ns for p in Path(sw["dir"], "runs").rglob("*") if p.is_file()}
    again = sweep.main(["--config", str(path), "--out", str(out), "--quiet"])
    assert [r["session"] for r in again] == ["skipped", "skipped"]
    assert [r["eval_mean_reward"] for r in again] == [r["eval_mean_reward"] for r in rows]
    assert {p: p.stat().st_mtime_ns for p in Path(sw["dir"], "runs").rglob("*") if p.is_file()} == before
    t_end = time.perf_counter()
    print(
        f"sweep smoke: killed after {t_killed - t_ray:.1f} s, restart {t_restarted - t_killed:.1f} s, "
        f"second restart {t_end - t_restarted:.1f} s, total {t_end - t_ray:.1f} s"
    )


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow  # Ray: a local cluster or trials in it
def test_sweep_on_a_ray_cluster_through_address(tmp_path):
    """`--address` against a real cluster: a head node started by `ray start --head` (token authentication, as Ray's
    default), one trial run on it to a complete run folder, the results table printed; then the cluster is stopped."""
    pytest.importorskip("ray.tune", reason="Ray Tune is not installed (pip install 'crawler_gym[sweep]')")
    ray_bin = Path(sys.executable).with_name("ray")
    if not ray_bin.exists():
        pytest.skip("the `ray` command is not beside this Python")
    port = _free_port()
    env = {
        **os.environ,
        "RAY_AUTH_MODE": "token",
        "RAY_USAGE_STATS_ENABLED": "0",
        "RAY_AUTH_TOKEN_PATH": str(tmp_path / "auth_token"),
    }
    (tmp_path / "auth_token").write_text("crawler-gym-test-token-0123456789abcdef")
    # Its own short temp dir (Ray's socket paths must stay short): the cluster's address file goes there, not into
    # /tmp/ray where a later bare ray.init() would find it. --block keeps the head's processes in this process
    # group, so killing the group stops exactly this cluster (`ray stop` would stop every Ray of the user).
    temp_dir = tempfile.mkdtemp(prefix="cgray", dir="/tmp")
    head = subprocess.Popen(
        [
            str(ray_bin),
            "start",
            "--head",
            "--block",
            f"--port={port}",
            "--num-cpus=1",
            "--include-dashboard=false",
            "--disable-usage-stats",
            f"--temp-dir={temp_dir}",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        path = _sweep_file(tmp_path, stem="sweep_cluster", seeds=[0])
        out = tmp_path / "sweeps"
        sweep = [sys.executable, "-m", "training.sweep", "--config", str(path)]
        cmd = [*sweep, "--out", str(out), "--address", f"127.0.0.1:{port}"]
        done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-3000:], head.poll())
        run = out / "sweep_cluster" / "runs" / "ppo_smoke_s0"
        assert train.run_status(run)["status"] == "complete" and (run / "model.zip").exists()
        rows = _rows(out / "sweep_cluster")
        assert [(r["trial"], r["status"], r["num_timesteps"]) for r in rows] == [("ppo_smoke_s0", "complete", "2048")]
        assert "ppo_smoke_s0" in done.stdout
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait()
        shutil.rmtree(temp_dir, ignore_errors=True)


@pytest.mark.slow  # Ray: a local cluster or trials in it
def test_address_without_a_cluster_is_one_line(tmp_path):
    """Nothing listening at the address (ray.init alone retries for minutes) or a malformed one: exit 2, one line."""
    pytest.importorskip("ray.tune", reason="Ray Tune is not installed (pip install 'crawler_gym[sweep]')")
    path = _sweep_file(tmp_path, seeds=[0])
    env = {k: v for k, v in os.environ.items() if k != "RAY_AUTH_MODE"}
    sweep = [sys.executable, "-m", "training.sweep", "--config", str(path)]
    cmd = [*sweep, "--out", str(tmp_path / "s"), "--address", f"127.0.0.1:{_free_port()}"]
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    err = done.stderr.strip().splitlines()[-1]
    assert "--address 127.0.0.1:" in err and "no Ray cluster answers" in err
    for bad in ("head", "head:port", "head:70000"):
        done = subprocess.run([*cmd[:-1], bad], cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert done.returncode == 2 and "expected auto, HOST:PORT or ray://HOST:PORT" in done.stderr, done.stderr
