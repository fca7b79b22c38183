"""crawler-gym command line, run as a user runs it (a subprocess): user errors exit 2 with one line and no
traceback, help shows units and defaults, train / evaluate are forwarded."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args: str, cwd: Path = ROOT, timeout: float = 600) -> subprocess.CompletedProcess:
    # The timeout only catches a hang: on a loaded 2-core machine a fresh process compiling its kernels is slow.
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy"}
    return subprocess.run(
        [sys.executable, "-m", "crawler_gym.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def assert_user_error(res: subprocess.CompletedProcess, *words: str) -> str:
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr + res.stdout
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


#: A process per case: every subcommand and kind of check keeps a case in the fast tier, the other cases are slow.
SLOW = pytest.mark.slow


@pytest.mark.parametrize(
    "args, words",
    [
        (["render", "--step-height", "160"], ["crawler-gym render", "--step-height", "(0, 0.4] m", "metres", "160"]),
        pytest.param(["render", "--step-height", "abc"], ["--step-height", "(0, 0.4] m"], marks=SLOW),
        (["render", "--policy", "nope.zip"], ["--policy", "nope.zip", "not found"]),
        pytest.param(["render", "--format", "avi"], ["--format", "avi"], marks=SLOW),
        (["reproduce", "--dt", "0"], ["crawler-gym reproduce", "--dt", "dt"]),
        pytest.param(["reproduce", "--dt", "1"], ["--dt"], marks=SLOW),
        (["all", "--episodes", "0"], ["crawler-gym all", "--episodes", ">= 1", "0"]),
        (["frobnicate"], ["crawler-gym", "frobnicate"]),
        (["evaluate", "--heights", "0.3:0.1:0.01"], ["crawler-gym evaluate", "--heights", "LO:HI:STEP"]),
        pytest.param(["evaluate", "--episodes", "0"], ["crawler-gym evaluate", "--episodes"], marks=SLOW),
        pytest.param(["evaluate", "--policy", "nope.zip"], ["--policy", "nope.zip"], marks=SLOW),
        (["evaluate", "--env-kwargs", '{"obs_nosie": 0.1}'], ["--env-kwargs", "obs_nosie"]),
        pytest.param(["evaluate", "--env-id", "CartPole-v1"], ["--env-id", "CartPole-v1"], marks=SLOW),
    ],
)
def test_user_errors_are_one_line_exit_2(args, words, tmp_path):
    res = run(*args, "--out", str(tmp_path / "out")) if args[0] not in ("frobnicate",) else run(*args)
    assert_user_error(res, *words)
    assert not (tmp_path / "out").exists()  # nothing run, nothing written


def test_no_command_shows_help():
    res = run()
    assert res.returncode == 2 and "Traceback" not in res.stderr
    for cmd in ("reproduce", "render", "train", "evaluate", "all"):
        assert cmd in res.stdout
    assert res.stdout.startswith("usage: crawler-gym")


def test_help_has_units_and_defaults():
    out = run("render", "--help").stdout
    assert "step height [m] (default: 0.16)" in " ".join(out.split())
    out = " ".join(run("reproduce", "--help").stdout.split())
    assert "physics time step [s] (default: 0.001)" in out
    out = " ".join(run("evaluate", "--help").stdout.split())
    assert "step heights [m], HI included (default: 0.10:0.22:0.005)" in out and "robustness" in out
    out = " ".join(run("all", "--help").stdout.split())
    assert "(default: 100)" in out


@pytest.mark.slow  # seven --help processes; test_help_has_units_and_defaults is the fast tier's
def test_help_names_each_command_once_and_each_default_once():
    """Each subcommand's usage names it as ``crawler-gym <sub>``; no option shows a default twice (a hand-written
    "(default: ...)" and the formatter's) or an empty "(default: None)"; no reST markup in the top-level help."""
    top = run("--help").stdout
    assert top.startswith("usage: crawler-gym") and "``" not in top
    for sub in (["evaluate"], ["evaluate", "robustness"], ["evaluate", "seeds"], ["render"], ["reproduce"], ["all"]):
        res = run(*sub, "--help")
        assert res.returncode == 0, res.stderr
        out = " ".join(res.stdout.split())
        assert out.startswith(f"usage: crawler-gym {' '.join(sub)} "), out[:80]
        assert "``" not in out
        assert "(default: None)" not in out and "(default: False)" not in out
        assert not re.search(r"\(default: [^)]*\) \(default:", out), out
    out = " ".join(run("evaluate", "--help").stdout.split())
    assert "repeatable (default: baseline) --heights" in out  # the hand-written default, once


def test_python_m_training_evaluate_is_the_evaluate_command():
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    res = subprocess.run(
        [sys.executable, "-m", "training.evaluate", "--help"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout == run("evaluate", "--help").stdout


def test_train_usage_names_crawler_gym_train():
    assert run("train", "--help").stdout.startswith("usage: crawler-gym train ")


def test_train_is_forwarded():
    res = run("train", "--help")
    assert res.returncode == 0 and "--config" in res.stdout and "--total-timesteps" in res.stdout


def test_evaluate_runs_and_shows_a_progress_bar(tmp_path):
    res = run(
        "evaluate",
        "--heights",
        "0.16:0.165:0.005",
        "--episodes",
        "4",
        "--num-envs",
        "8",
        "--no-friction-sweep",
        "--no-profile",
        "--out",
        str(tmp_path),
    )
    assert res.returncode == 0, res.stderr
    assert "baseline: 162.5 mm (95 % CI 160.0-165.0 mm)" in res.stdout
    assert "height sweep" in res.stderr  # the tqdm bar's description
    assert (tmp_path / "success_vs_height.csv").is_file()


@pytest.mark.slow  # the shipped policy on 64 crawlers through whole episodes
def test_readme_examples_run():
    """The README's environment examples (a random agent, the shipped model on 64 crawlers) run as written."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## The environment") : text.index("## The paper, reproduced")]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 2
    for code in blocks:
        res = subprocess.run(
            [sys.executable, "-c", code],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=300,
            env={**os.environ, "NUMBA_NUM_THREADS": "1"},
        )
        assert res.returncode == 0, res.stderr
    assert "climbed 175 mm: 100% of 64 random start gaps" in res.stdout  # the shipped policy holds 175 mm
