"""A real (non-editable) install: build the wheel, install it without dependencies into an empty target and run
it from outside the repository. The shipped models must come with it and no top-level ``training`` package."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("crawler_gym", "pyproject.toml", "README.md", "LICENSE")


def _setuptools_major() -> int:
    from importlib import metadata

    try:
        return int(metadata.version("setuptools").split(".")[0])
    except (metadata.PackageNotFoundError, ValueError):
        return 0


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from a copy of the sources (so the build leaves no build/ or egg-info in the checkout)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")
    for name in SOURCES:
        p = ROOT / name
        assert p.exists(), f"{name} is missing from the checkout"  # a missing LICENSE is not skipped silently
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=ignore)
        else:
            shutil.copy2(p, src / name)
    # Build with this interpreter's setuptools when it is new enough for pyproject's build-system (an SPDX license
    # string needs >= 77); otherwise let pip build in isolation, fetching what build-system.requires says.
    isolation = [] if _setuptools_major() < 77 else ["--no-build-isolation"]
    res = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", *isolation, "--quiet", "-w", str(tmp), "."],
        cwd=src,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert "License classifiers are deprecated" not in res.stderr and "license" not in res.stderr.lower(), res.stderr
    (whl,) = tmp.glob("crawler_gym-*.whl")
    return whl


def test_wheel_carries_the_models_and_no_generic_top_level_name(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names}
    assert all(t == "crawler_gym" or t.startswith("crawler_gym-") for t in top), top
    for f in ("model.zip", "vecnormalize.pkl", "config.yaml", "training_summary.json"):
        assert f"crawler_gym/models/ppo_crawler_step/{f}" in names
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(meta).decode()
    assert "License-Expression: MIT" in text and "License-File: LICENSE" in text
    # The license text itself ships (PEP 639: dist-info/licenses/), the checkout's LICENSE byte for byte.
    (lic,) = [n for n in names if n.endswith(".dist-info/licenses/LICENSE")]
    assert zipfile.ZipFile(wheel).read(lic) == (ROOT / "LICENSE").read_bytes()
    assert (
        "crawler-gym = crawler_gym.cli:main"
        in zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
    )


def test_wheel_carries_a_numpy_export_of_every_shipped_model(wheel):
    from crawler_gym.policies import MODELS_DIR

    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = sorted(d.name for d in MODELS_DIR.iterdir() if (d / "model.zip").is_file())
    assert len(shipped) == 6, shipped  # the four policies of the step, stairs and course, the teacher and its student
    for name in shipped:
        assert f"crawler_gym/models/{name}/model.npz" in names, name


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """The wheel installed without dependencies into an empty target, and the environment to run it with."""
    target = tmp_path_factory.mktemp("site")
    res = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target", str(target), str(wheel)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    # -S (below): no site processing, so neither the dev checkout's editable hook nor its .pth files are active;
    # the dependencies come from this interpreter's site-packages, put on the path after the target.
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(target), *deps]),
        "NUMBA_NUM_THREADS": "1",
        "MPLBACKEND": "Agg",
        "SDL_VIDEODRIVER": "dummy",
    }
    return target, env


def run_installed(installed, code: str, *args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-S", "-c", code, *args],
        cwd=cwd,
        env=installed[1],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def run_checkout(code: str, *args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter on the checkout (its numba cache is warm: a run of the physics from the
    installed copy would compile every kernel again, minutes)."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy"}
    return subprocess.run(
        [sys.executable, "-c", code, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


def blocking(*packages: str) -> str:
    """Python source that makes ``packages`` (and their submodules) fail to import, as if not installed (the
    interpreter running the tests has every extra)."""
    return (
        "import sys\n"
        "class _NotInstalled:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        f"        if name.partition('.')[0] in {set(packages)!r}:\n"
        "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
        "sys.meta_path.insert(0, _NotInstalled())\n"
    )


#: Not in a plain ``pip install crawler_gym``: the train extra's packages.
TRAIN_EXTRA = ("torch", "stable_baselines3", "sb3_contrib")
CLI = "from crawler_gym.cli import main\nsys.exit(main(sys.argv[1:]))\n"


def test_installed_wheel_finds_the_shipped_model_from_outside_the_repo(installed, tmp_path):
    target = installed[0]
    assert not (target / "training").exists()
    code = (
        "import crawler_gym, crawler_gym.policies as p, importlib.util as u\n"
        "m = p.shipped_model()\n"
        "print(crawler_gym.__file__); print(m); print(m.is_file()); print(u.find_spec('training') is None)\n"
    )
    res = run_installed(installed, code, cwd=tmp_path, timeout=120)
    assert res.returncode == 0, res.stderr
    mod_file, model, exists, no_training = res.stdout.split("\n")[:4]
    assert Path(mod_file).is_relative_to(target) and Path(model).is_relative_to(target)
    assert exists == "True", model
    assert no_training == "True"  # `import training` fails: the distribution claims no generic name


def test_plain_install_runs_every_shipped_policy_in_numpy(installed, tmp_path):
    """Without torch and SB3, ``load_policy`` gives each shipped model's numpy export (checked against the zip and
    statistics beside it), and it acts on a batch and on one observation."""
    code = blocking(*TRAIN_EXTRA) + (
        "import numpy as np\n"
        "from crawler_gym.policies import MODELS_DIR, load_policy\n"
        "for d in sorted(MODELS_DIR.iterdir()):\n"
        "    pol = load_policy(d)\n"
        "    a = pol.predict(np.zeros((3, pol.obs_dim), np.float32))[0]\n"
        "    b = pol.predict(np.zeros(pol.obs_dim, np.float32))[0]\n"
        "    print(d.name, type(pol).__name__, a.shape, b.shape, bool(np.all(np.abs(a) <= 1)))\n"
        "print([m for m in sys.modules if m.partition('.')[0] in ('torch', 'stable_baselines3')])\n"
    )
    res = run_installed(installed, code, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 7 and all(r.endswith(" NumpyPolicy (3, 1) (1,) True") for r in lines[:6]), lines
    assert lines[-1] == "[]", lines  # neither was imported


def test_without_the_train_extra_the_shipped_policy_renders(tmp_path):
    code = blocking(*TRAIN_EXTRA) + CLI
    out = tmp_path / "render"
    model = ROOT / "crawler_gym" / "models" / "ppo_crawler_step"
    res = run_checkout(code, "render", "--policy", str(model), "--max-steps", "5", "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    (gif,) = out.glob("*.gif")
    assert gif.stat().st_size > 1000


def _model_without_export(tmp_path: Path) -> Path:
    from crawler_gym.policies import shipped_model

    run = tmp_path / "run"
    run.mkdir()
    shutil.copy2(shipped_model(), run / "model.zip")
    return run / "model.zip"


@pytest.mark.parametrize(
    ("blocked", "args", "words"),
    [
        (
            ("pygame",),
            ["render"],
            ['crawler-gym render: error: rendering needs pygame: pip install "crawler_gym[render]"'],
        ),
        (("moviepy",), ["render", "--format", "mp4"], ['MP4 output needs moviepy: pip install "crawler_gym[video]"']),
        (
            TRAIN_EXTRA,
            ["render", "--policy", "MODEL"],
            ["--policy", "needs stable-baselines3: pip install 'crawler_gym[train]'", "export_policy"],
        ),
        # evaluate imports the evaluation stack before it refuses (a few seconds): render-model-sb3 is the fast case.
        pytest.param(
            TRAIN_EXTRA, ["evaluate", "--policy", "MODEL"], ["--policy", "crawler_gym[train]"], marks=pytest.mark.slow
        ),
    ],
    ids=["render-pygame", "render-mp4-moviepy", "render-model-sb3", "evaluate-model-sb3"],
)
def test_a_missing_extra_is_one_line_naming_it(installed, tmp_path, blocked, args, words):
    model = _model_without_export(tmp_path)
    out = tmp_path / "out"
    args = [str(model) if a == "MODEL" else a for a in args]
    res = run_installed(
        installed,
        blocking(*blocked) + CLI,
        *args,
        "--max-steps" if args[0] == "render" else "--episodes",
        "3",
        "--out",
        str(out),
        cwd=tmp_path,
    )
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr + res.stdout
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not out.exists()


@pytest.mark.slow  # the four runs of the paper's reproduction
def test_reproduce_without_tqdm_prints_progress_lines(tmp_path):
    """tqdm is optional: without it ``crawler-gym reproduce`` still tells on stderr which stage runs."""
    out = tmp_path / "repro"
    res = run_checkout(blocking("tqdm") + CLI, "reproduce", "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert lines[0] == "reproduction: 0/4 runs done, now 160 mm run", lines
    assert lines[-1] == "reproduction: 4/4 runs done", lines
    assert len(lines) == 5 and "Traceback" not in res.stderr, lines
    assert (out / "reproduction.json").is_file()
