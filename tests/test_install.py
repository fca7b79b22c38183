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
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=ignore)
        elif p.is_file():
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
    assert "License-Expression: MIT" in text
    assert (
        "crawler-gym = crawler_gym.cli:main"
        in zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
    )


def test_installed_wheel_finds_the_shipped_model_from_outside_the_repo(wheel, tmp_path):
    target = tmp_path / "site"
    res = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target", str(target), str(wheel)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert not (target / "training").exists()
    # -S: no site processing, so neither the dev checkout's editable hook nor its .pth files are active; the
    # dependencies come from this interpreter's site-packages, put on the path after the target.
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), *deps]), "NUMBA_NUM_THREADS": "1"}
    code = (
        "import crawler_gym, crawler_gym.policies as p, importlib.util as u\n"
        "m = p.shipped_model()\n"
        "print(crawler_gym.__file__); print(m); print(m.is_file()); print(u.find_spec('training') is None)\n"
    )
    res = subprocess.run(
        [sys.executable, "-S", "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    mod_file, model, exists, no_training = res.stdout.split("\n")[:4]
    assert Path(mod_file).is_relative_to(target) and Path(model).is_relative_to(target)
    assert exists == "True", model
    assert no_training == "True"  # `import training` fails: the distribution claims no generic name
