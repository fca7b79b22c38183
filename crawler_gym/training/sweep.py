"""Sweeps: seeds x algorithms x configs (x a grid of overrides) as Ray Tune trials, each an ordinary training run.

    python -m training.sweep --config configs/sweep_algos.yaml [--out DIR] [--address ADDR] [--num-cpus N]

A sweep file (``configs/sweep_*.yaml``):

    configs: [ppo.yaml, recurrent_ppo.yaml, sac.yaml]   # training configs (relative to this file); each names its algo
    algos: null                                           # or e.g. [PPO, RecurrentPPO]: each config with each algo
    seeds: [0, 1, 2, 3, 4]
    overrides: {total_timesteps: 2000000}                # dotted keys applied to every trial
    grid: {gamma: [0.99, 0.995]}                          # optional: dotted key -> values, crossed with the rest
    num_cpus: 1                                           # Ray CPUs per trial (each trial trains with torch_threads)
    max_concurrent_trials: null                           # null: as many as the CPUs allow
    out: runs/sweeps                                      # the sweep folder is <out>/<name>
    name: null                                            # null: the sweep file's stem

- Ray: an embedded local Ray by default (this machine's cores, nothing to start, CPU only); ``--address`` (e.g.
  ``auto``, ``head:6379`` or ``ray://head:10001``) runs the same sweep on a Ray cluster, whose nodes must then see
  the sweep folder at the same path (a shared file system) and have crawler_gym installed. A cluster started with
  ``ray start --head`` (Ray >= 2.59) uses token authentication: run the sweep with ``RAY_AUTH_MODE=token`` (the
  token from ``~/.ray/auth_token`` or ``RAY_AUTH_TOKEN``). Tested against a real ``ray start --head`` cluster
  (tests/test_sweep.py).
- Each trial is ``crawler_gym.training.train.train`` into its own run folder ``<sweep>/runs/<trial name>``, the name
  made from the trial's config (``ppo_s3``, ``ppo_RecurrentPPO_s3`` with ``algos``, ``ppo_s3_gamma=0.99``), and
  reports to Tune after every evaluation through ``train(callbacks=...)`` (``eval_success_rate``,
  ``eval_mean_reward``, ``num_timesteps``, ``wall_time_s``).
- Restart: the same command continues a killed sweep. Tune's own experiment state is restored when the sweep file is
  unchanged (``Tuner.restore``, finished trials are not run again); in any case a trial whose run folder is complete
  for its config (``run.json``) reports its summary and returns without training, and an unfinished one resumes
  from its newest checkpoint.
- At the end one results table, one row per trial, read from the run folders: ``<sweep>/results.csv``, also printed.
"""

from __future__ import annotations

import argparse
import copy
import csv
import hashlib
import json
import math
import os
import re
import socket
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from ..cli_args import ArgumentParser
from .config import ALGOS, ConfigError, algo_class, canonical_algo, fingerprint, load_config, read_config
from .run_folder import RUN_FILE, SUMMARY_FILE, run_status
from .train import train

#: Keys of a sweep file, with their defaults.
SWEEP_DEFAULTS: dict[str, Any] = {
    "configs": [],
    "algos": None,
    "seeds": [0],
    "overrides": {},
    "grid": {},
    "num_cpus": 1,
    "max_concurrent_trials": None,
    "out": "runs/sweeps",
    "name": None,
}
RESULTS_FILE = "results.csv"
SWEEP_FILE = "sweep.json"
#: Result table columns (after the grid's keys).
COLUMNS = [
    "trial",
    "config",
    "algo",
    "seed",
    "session",
    "status",
    "num_timesteps",
    "wall_time_s",
    "eval_success_rate",
    "eval_mean_reward",
    "best_eval_mean_reward",
    "run_dir",
]
#: Thread caps for trial processes (the trials share the cores: one thread each unless the user set otherwise).
_THREAD_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


# ----------------------------------------------------------------------------------------------------- the plan
def load_sweep(path: str | Path, out: str | Path | None = None) -> dict[str, Any]:
    """The sweep file at ``path`` merged over ``SWEEP_DEFAULTS``, validated, with its trial list (``trials``)
    built and every trial's training config validated (a typo fails here, before Ray starts)."""
    path = Path(path)
    with open(path) as fh:
        raw = yaml.safe_load(fh) or {}
    src = str(path)
    if not isinstance(raw, dict):
        raise ValueError(f"{src}: expected a mapping at the top level, got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(SWEEP_DEFAULTS))
    if unknown:
        raise ValueError(f"{src}: unknown sweep key(s) {unknown}; allowed: {sorted(SWEEP_DEFAULTS)}")
    sw = {**copy.deepcopy(SWEEP_DEFAULTS), **raw}
    configs = sw["configs"]
    if not isinstance(configs, list) or not configs or not all(isinstance(c, str) for c in configs):
        raise ValueError(f"{src}: configs must be a non-empty list of config paths, got {configs!r}")
    seeds = sw["seeds"]
    if (
        not isinstance(seeds, list)
        or not seeds
        or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)
    ):
        raise ValueError(f"{src}: seeds must be a non-empty list of ints >= 0, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"{src}: seeds must not repeat, got {seeds!r}")
    for key in ("overrides", "grid"):
        if not isinstance(sw[key] or {}, dict):
            raise ValueError(f"{src}: {key} must be a mapping, got {sw[key]!r}")
        sw[key] = dict(sw[key] or {})
    for key, values in sw["grid"].items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{src}: grid.{key} must be a non-empty list of values, got {values!r}")
    n = sw["num_cpus"]
    if isinstance(n, bool) or not isinstance(n, (int, float)) or n <= 0:
        raise ValueError(f"{src}: num_cpus must be a number > 0, got {n!r}")
    m = sw["max_concurrent_trials"]
    if m is not None and (isinstance(m, bool) or not isinstance(m, int) or m < 1):
        raise ValueError(f"{src}: max_concurrent_trials must be null or an int >= 1, got {m!r}")
    name = sw["name"] or path.stem
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", str(name)):
        raise ValueError(f"{src}: name must use letters, digits, '_', '.', '-', got {name!r}")
    root = Path(out) if out is not None else Path(sw["out"])
    if out is None and not root.is_absolute():
        root = Path.cwd() / root
    sw["name"], sw["dir"] = str(name), str((root / str(name)).resolve())

    config_paths = []
    for c in configs:
        p = (path.parent / c).resolve()
        if not p.is_file():
            raise ValueError(f"{src}: config {c} not found (looked for {p})")
        config_paths.append(p)
    stems = [p.stem for p in config_paths]
    if len(set(stems)) != len(stems):
        raise ValueError(f"{src}: configs must have distinct file names (they name the trials), got {stems}")

    grid_points: list[dict[str, Any]] = [{}]
    for key, values in sw["grid"].items():
        grid_points = [{**g, key: v} for g in grid_points for v in values]
    trials = []
    algos = sw["algos"]
    if algos is not None:
        if not isinstance(algos, list) or not algos:
            raise ValueError(f"{src}: algos must be null or a non-empty list of {sorted(ALGOS)}, got {algos!r}")
        try:
            algos = [canonical_algo(a) for a in algos]
        except ValueError as exc:
            raise ValueError(f"{src}: algos: {exc}") from None
        if len(set(algos)) != len(algos):
            raise ValueError(f"{src}: algos must not repeat, got {algos!r}")
    for cpath in config_paths:
        for algo in algos or [None]:
            stem, algo_over = cpath.stem, {}
            if algo is not None:
                # The config's hyperparameters with another algorithm: its policy where that algorithm has it,
                # else the algorithm's default MLP policy (MlpLstmPolicy for RecurrentPPO).
                policy = read_config(cpath).get("policy")
                algo_over = {"algo": algo}
                if policy is not None and policy not in algo_class(algo).policy_aliases:
                    algo_over["policy"] = None
                stem = f"{cpath.stem}_{algo}"
            for seed in seeds:
                for point in grid_points:
                    overrides = {**sw["overrides"], **algo_over, **point, "seed": seed, "progress_bar": False}
                    try:
                        cfg = load_config(cpath, overrides)
                    except ValueError as exc:
                        raise ValueError(f"{src}: trial {stem} seed {seed} {point or ''}: {exc}") from None
                    tname = trial_name(stem, seed, point)
                    trials.append(
                        {
                            "name": tname,
                            "config": str(cpath),
                            "seed": seed,
                            "grid": point,
                            "algo": cfg["algo"],
                            "overrides": overrides,
                            "fingerprint": fingerprint(cfg),
                            "out": str(Path(sw["dir"]) / "runs" / tname),
                        }
                    )
    names = [t["name"] for t in trials]
    if len(set(names)) != len(names):
        raise ValueError(f"{src}: trial names collide ({names}); make the grid values distinct")
    sw["trials"] = trials
    sw["fingerprint"] = hashlib.sha256(
        json.dumps(
            [(t["name"], t["fingerprint"], t["overrides"]) for t in trials], sort_keys=True, default=repr
        ).encode()
    ).hexdigest()[:16]
    return sw


def trial_name(stem: str, seed: int, point: Mapping[str, Any]) -> str:
    """``ppo_s3`` or ``ppo_s3_gamma=0.99_eval.n_envs=8``: the run folder's name, from the trial's config only."""
    parts = [f"{stem}_s{seed}"] + [f"{k}={json.dumps(v, separators=(',', ':'))}" for k, v in point.items()]
    name = re.sub(r"[^A-Za-z0-9_.=,-]+", "-", "_".join(parts))
    if len(name) > 120:  # file-name limits: keep a readable head and a hash of the whole
        name = f"{name[:100]}_{hashlib.sha256(name.encode()).hexdigest()[:12]}"
    return name


# --------------------------------------------------------------------------------------------------- the trial
def _num(value: Any) -> float:
    return float("nan") if value is None else float(value)


def run_trial(params: dict[str, Any]) -> None:
    """Ray Tune function trainable: one training run (skipped if its folder is complete for its config)."""
    from ray import tune

    trial = params["trial"]
    for key, value in _THREAD_ENV.items():
        os.environ.setdefault(key, value)
    cfg = load_config(trial["config"], trial["overrides"])
    out = Path(trial["out"])
    status = run_status(out)
    fp = fingerprint(cfg)
    mine = status is not None and status.get("fingerprint") == fp
    if (
        status is not None
        and mine
        and status.get("status") == "complete"
        and int(status.get("num_timesteps", 0)) >= cfg["total_timesteps"]
    ):
        summary = json.loads((out / SUMMARY_FILE).read_text())
        tune.report(_final(summary, skipped=True))
        return

    def report(record: dict[str, Any]) -> None:
        tune.report({k: _num(v) if k != "eval_index" else v for k, v in record.items()} | {"trial_done": False})

    summary = train(cfg, out, resume=mine, callbacks=[report])
    tune.report(_final(summary, skipped=False))


def _final(summary: Mapping[str, Any], skipped: bool) -> dict[str, Any]:
    last = summary.get("last_eval") or {}
    return {
        "num_timesteps": int(summary["num_timesteps"]),
        "eval_mean_reward": _num(last.get("mean_reward")),
        "eval_success_rate": _num(last.get("success_rate")),
        "wall_time_s": float(summary["wall_time_s"]),
        "trial_done": True,
        "skipped": skipped,
    }


# --------------------------------------------------------------------------------------------------- the sweep
def _probe(address: str, timeout: float = 10.0) -> None:
    """Refuses a ``host:port`` (or ``ray://host:port``) address where nothing accepts a connection, in one line:
    ``ray.init`` itself keeps retrying such an address for minutes. ``auto``/``local`` are Ray's to resolve."""
    if address in ("auto", "local"):
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--address {address}: expected auto, HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ConfigError(f"--address {address}: no Ray cluster answers at {host}:{port} ({exc})") from None


def run_sweep(
    sw: Mapping[str, Any], address: str | None = None, num_cpus: int | None = None, verbose: int = 1
) -> list[dict[str, Any]]:
    """Run the trials of ``sw`` (``load_sweep``) on Ray Tune; returns the results table (also written as CSV)."""
    import ray
    from ray import tune

    sweep_dir = Path(sw["dir"])
    sweep_dir.mkdir(parents=True, exist_ok=True)
    state = {"fingerprint": sw["fingerprint"], "trials": [t["name"] for t in sw["trials"]]}
    (sweep_dir / SWEEP_FILE).write_text(json.dumps(state, indent=1))
    env_vars = {k: os.environ.get(k, v) for k, v in _THREAD_ENV.items()}
    started = not ray.is_initialized()
    if started:
        if address:
            _probe(address)
            try:
                ray.init(address=address, runtime_env={"env_vars": env_vars}, log_to_driver=verbose > 0)
            except (ConnectionError, TimeoutError, RuntimeError, ValueError) as exc:
                first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
                # Ray >= 2.59's `ray start` turns token authentication on, and a driver without RAY_AUTH_MODE=token
                # is then refused with this same generic message (the token itself comes from RAY_AUTH_TOKEN,
                # RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token).
                hint = (
                    "; if the cluster uses token authentication, set RAY_AUTH_MODE=token (and RAY_AUTH_TOKEN "
                    "if ~/.ray/auth_token is not its token)"
                    if not os.environ.get("RAY_AUTH_MODE")
                    else ""
                )
                raise ConfigError(f"--address {address}: cannot connect to a Ray cluster ({first}){hint}") from None
        else:
            # Embedded local Ray: this machine's cores, no dashboard, nothing left running after the sweep, and no
            # usage report sent from it unless the user asked for one. address="local": a new instance even when
            # another Ray runs here (or a dead one left its address in /tmp/ray/ray_current_cluster, which a bare
            # ray.init() would try to join).
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            ray.init(
                address="local",
                num_cpus=num_cpus or os.cpu_count(),
                num_gpus=0,
                include_dashboard=False,
                runtime_env={"env_vars": env_vars},
                log_to_driver=verbose > 0,
            )
    trainable = tune.with_resources(run_trial, {"cpu": float(sw["num_cpus"])})
    param_space = {"trial": tune.grid_search(list(sw["trials"]))}
    # One Tune experiment per sweep content: a changed sweep file starts a new experiment beside the old one
    # (whose run folders stay and are reused where a trial's config is unchanged).
    exp_name = f"tune-{sw['fingerprint']}"
    exp_path = sweep_dir / exp_name
    t0, started_at = time.perf_counter(), time.time()
    if tune.Tuner.can_restore(str(exp_path)):
        print(f"sweep {sw['name']}: restoring the Tune experiment {exp_path} (finished trials are not run again)")
        tuner = tune.Tuner.restore(
            str(exp_path), trainable=trainable, resume_unfinished=True, resume_errored=True, param_space=param_space
        )
    else:
        tuner = tune.Tuner(
            trainable,
            param_space=param_space,
            tune_config=tune.TuneConfig(
                num_samples=1,
                max_concurrent_trials=sw["max_concurrent_trials"],
                reuse_actors=True,  # a trial process keeps torch/SB3/numba imported for the next trial
                trial_name_creator=lambda t: t.config["trial"]["name"],
                trial_dirname_creator=lambda t: t.config["trial"]["name"],
            ),
            run_config=tune.RunConfig(
                name=exp_name,
                storage_path=str(sweep_dir),
                verbose=verbose,
                failure_config=tune.FailureConfig(max_failures=0),
            ),
        )
    try:
        grid = tuner.fit()
    finally:
        if started:
            ray.shutdown()  # the embedded Ray ends with the sweep
    # What this invocation did per trial: "trained" (its run folder was written now), "skipped" (finished before:
    # restored by Tune or found complete in its run folder), "error".
    sessions: dict[str, str] = {}
    results = [grid[i] for i in range(len(grid))]  # a ResultGrid is indexed, it has no __iter__
    errors = {(r.config or {}).get("trial", {}).get("name") for r in results if r.error is not None}
    for t in sw["trials"]:
        run_file = Path(t["out"]) / RUN_FILE
        if t["name"] in errors:
            sessions[t["name"]] = "error"
        elif run_file.is_file():
            sessions[t["name"]] = "trained" if run_file.stat().st_mtime >= started_at else "skipped"
    rows = results_table(sw, sessions)
    write_table(rows, sweep_dir / RESULTS_FILE, list(sw["grid"]))
    print(f"sweep {sw['name']}: {len(rows)} trials in {time.perf_counter() - t0:.0f} s -> {sweep_dir / RESULTS_FILE}")
    print(format_table(rows, list(sw["grid"])))
    return rows


def results_table(sw: Mapping[str, Any], sessions: Mapping[str, str] | None = None) -> list[dict[str, Any]]:
    """One row per trial, read from its run folder (so a table can be rebuilt without Ray)."""
    rows = []
    for t in sw["trials"]:
        out = Path(t["out"])
        status = run_status(out)
        summary_path = out / SUMMARY_FILE
        summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
        last = summary.get("last_eval") or {}
        complete = (
            status is not None and status.get("status") == "complete" and status.get("fingerprint") == t["fingerprint"]
        )
        row = {
            **{f"grid.{k}": v for k, v in t["grid"].items()},
            "trial": t["name"],
            "config": Path(t["config"]).name,
            "algo": t["algo"],
            "seed": t["seed"],
            "session": (sessions or {}).get(t["name"], "not run"),
            "status": "complete" if complete else ("missing" if status is None else status.get("status", "?")),
            "num_timesteps": summary.get("num_timesteps") if complete else None,
            "wall_time_s": round(summary["wall_time_s"], 1) if complete else None,
            "eval_success_rate": last.get("success_rate") if complete else None,
            "eval_mean_reward": last.get("mean_reward") if complete else None,
            "best_eval_mean_reward": summary.get("best_eval_mean_reward") if complete else None,
            "run_dir": str(out),
        }
        rows.append(row)
    return rows


def write_table(rows: list[dict[str, Any]], path: Path, grid_keys: list[str]) -> None:
    cols = [f"grid.{k}" for k in grid_keys] + COLUMNS
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if r.get(k) is None else r.get(k) for k in cols})
    os.replace(tmp, path)


def format_table(rows: list[dict[str, Any]], grid_keys: list[str]) -> str:
    cols = [f"grid.{k}" for k in grid_keys] + [c for c in COLUMNS if c != "run_dir"]

    def cell(v: Any) -> str:
        if v is None:
            return "-"
        if isinstance(v, float):
            return "nan" if math.isnan(v) else f"{v:.3g}"
        return str(v)

    table = [cols] + [[cell(r.get(c)) for c in cols] for r in rows]
    widths = [max(len(line[i]) for line in table) for i in range(len(cols))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(line, widths, strict=True)) for line in table)


# --------------------------------------------------------------------------------------------------------- cli
def build_parser(prog: str = "python -m training.sweep") -> argparse.ArgumentParser:
    ap = ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", required=True, help="sweep YAML (configs/sweep_*.yaml)")
    ap.add_argument(
        "--out",
        help="root folder of sweeps (default: the sweep file's out, runs/sweeps); the sweep folder is <out>/<name>",
    )
    ap.add_argument("--address", help="Ray cluster address (default: an embedded local Ray on this machine)")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the embedded local Ray (default: all cores)")
    ap.add_argument("--dry-run", action="store_true", help="list the trials and their run folders, run nothing")
    ap.add_argument("--quiet", action="store_true", help="less Ray Tune output")
    return ap


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.num_cpus is not None and args.num_cpus < 1:
        ap.error(f"--num-cpus must be >= 1, got {args.num_cpus}")
    if args.address and args.num_cpus:
        ap.error("--num-cpus sets the embedded local Ray; a cluster (--address) has its own")
    try:
        sw = load_sweep(args.config, args.out)
    except (OSError, ValueError, yaml.YAMLError) as exc:
        ap.error(str(exc))
    if args.dry_run:
        for t in sw["trials"]:
            print(f"{t['name']}  {t['algo']}  {t['out']}")
        return results_table(sw)
    try:
        import ray  # noqa: F401
    except ImportError:
        ap.error("the sweep needs Ray Tune: pip install 'crawler_gym[sweep]'")
    try:
        return run_sweep(sw, address=args.address, num_cpus=args.num_cpus, verbose=0 if args.quiet else 1)
    except ConfigError as exc:
        ap.error(str(exc))
    raise AssertionError("unreachable")


if __name__ == "__main__":
    main()
