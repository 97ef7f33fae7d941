"""``rlctl <command> [hydra overrides]``: every command is a Hydra app over ``rlctl/conf``.

``compare`` and ``view`` read existing run directories and compose no config: they take
plain argparse arguments.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import json
import logging
import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from rlctl.apps.preflight import (
    check_optional_groups,
    check_renamed,
    lock_dir,
    lock_run_dir,
    preflight,
)
from rlctl.apps.sweep import record_failure, record_success
from rlctl.output.atomic import atomic_write_text
from rlctl.output.progress import mark_swept_keys
from rlctl.output.provenance import run_provenance
from rlctl.schema.checks import ArtifactError, ConfigError

# A command's job (torch, TorchRL, rerun, ...) is imported when the command runs: seconds
# that `rlctl --help`, a typo and every other command do not wait for.


USER_ERRORS = (ConfigError, ArtifactError, HydraException, OmegaConfBaseException)
"""A bad value, key or file: the user's to fix, reported in one line (exit status 2)."""


def _one_line(err: BaseException) -> str:
    """The error's first line, and its cause's (Hydra wraps OmegaConf's key/type errors)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    text = lines[0] if lines else type(err).__name__
    cause = err.__cause__
    if cause is not None and str(cause).strip():
        text += f": {str(cause).strip().splitlines()[0]}"
    return text


def user_errors(command: str):
    """Report a user's error (``USER_ERRORS``) as ``rlctl <command>: error: ...``, exit 2,
    no traceback.

    ``HYDRA_FULL_ERROR=1`` lets them through with their traceback, for debugging. Inside a
    Hydra app it must wrap the app's body: Hydra turns any exception escaping the app into
    a printed traceback and exit status 1, but lets ``SystemExit`` through.
    """

    def wrap(fn):
        @functools.wraps(fn)
        def run(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except USER_ERRORS as err:
                if os.environ.get("HYDRA_FULL_ERROR") == "1":
                    raise
                print(f"rlctl {command}: error: {_one_line(err)}", file=sys.stderr)
                raise SystemExit(2) from None

        return run

    return wrap


def _run_dir() -> Path:
    """This job's run directory, locked for it (a resume of it elsewhere is refused)."""
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    lock_dir(run_dir)
    return run_dir


def record_provenance(run_dir: Path) -> None:
    """``provenance.json`` for a new run; a resumed one keeps it and adds
    ``provenance.resume-<k>.json``, so the commit that started the run is never lost."""
    name, k = "provenance.json", 0
    while (run_dir / name).exists():
        k += 1
        name = f"provenance.resume-{k}.json"
    atomic_write_text(run_dir / name, json.dumps(run_provenance(), indent=2) + "\n")


def _job(body):
    """Run a job's ``body(run_dir)``. In a multirun a failure, a user error included, is
    recorded (``FAILED`` in its run directory) and the job returns NaN, so the other jobs
    run and keep their results; a single run fails normally (``user_errors`` reports)."""
    run_dir = _run_dir()
    record_provenance(run_dir)
    try:
        result = body(run_dir)
    except Exception as err:
        if HydraConfig.get().mode != RunMode.MULTIRUN:
            raise
        record_failure(run_dir, err)
        print(f"job {HydraConfig.get().job.num} failed: {_one_line(err)}", file=sys.stderr)
        return float("nan")
    record_success(run_dir)
    return result


@hydra.main(version_base=None, config_path="conf", config_name="eval")
@user_errors("eval")
def eval_app(cfg: DictConfig) -> float:
    """Returns the mean approach speed over scenarios and controllers, the reference (the
    benchmark, not a subject of the sweep) excepted: a sweep objective."""

    def body(run_dir):
        # the job, imported when it runs (see above)
        from rlctl.evaluate.job import run_eval
        from rlctl.policies.registry import REFERENCE

        summary = run_eval(cfg, run_dir)
        speeds = [
            s["mean_approach_speed"]
            for by_c in summary.values()
            for name, s in by_c.items()
            if name != REFERENCE
        ]
        return sum(speeds) / len(speeds)

    return _job(body)


@hydra.main(version_base=None, config_path="conf", config_name="train")
@user_errors("train")
def train_app(cfg: DictConfig) -> float:
    """Returns the final spawn-ahead approach speed of ``rl`` (the Optuna objective)."""

    def body(run_dir):
        # the job, imported when it runs (see above)
        from rlctl.schema.train import validate_train
        from rlctl.train.loop import train

        train_cfg = OmegaConf.to_object(cfg)
        validate_train(train_cfg)
        summary = train(train_cfg, run_dir)
        rl = summary.get("spawn_ahead", {}).get("rl", {})
        return rl.get("mean_approach_speed", float("nan"))

    return _job(body)


def _job_function(path: str):
    """``"module:function"`` -> the function, its module imported now (see above)."""
    module, name = path.split(":")
    return getattr(importlib.import_module(module), name)


def _typed_app(command: str, job: str):
    """A Hydra app that hands the function ``job`` names the config as its dataclass and
    the run directory."""

    @hydra.main(version_base=None, config_path="conf", config_name=command.replace("-", "_"))
    @user_errors(command)
    def app(cfg: DictConfig):
        return _job(lambda run_dir: _job_function(job)(OmegaConf.to_object(cfg), run_dir))

    return app


def _plain(job: str):
    """A plain command's ``main(args)``, imported when it runs."""
    return lambda args: _job_function(job)(args)


COMMANDS = {
    "eval": eval_app,
    "train": train_app,
    "analyze": _typed_app("analyze", "rlctl.analysis.job:run_analyze"),
    "discretize": _typed_app("discretize", "rlctl.analysis.job:run_discretize"),
    "export-c": _typed_app("export-c", "rlctl.analysis.job:run_export_c"),
    "reproduce": _typed_app("reproduce", "rlctl.apps.reproduce:run_reproduce"),
    "certify": _typed_app("certify", "rlctl.certify.job:run_certify"),
    "stress": _typed_app("stress", "rlctl.apps.stress:run_stress"),
}
PLAIN_COMMANDS = {
    "compare": _plain("rlctl.compare.job:main"),
    "view": _plain("rlctl.apps.view:main"),
}
SUMMARIES = {
    "eval": "evaluate controllers on scenarios: metrics.csv, summary.md, eval.rrd",
    "train": "train a SAC/PPO policy (experiment=NAME; resume=RUN continues one)",
    "analyze": "heat maps, arrow fields and consistency checks of a policy on a grid",
    "certify": "prove properties of the policy network on every grid cell (CROWN bounds)",
    "discretize": "the grid policy (DISCRETE RL) of a trained network, verified",
    "export-c": "a grid policy as a C header",
    "stress": "every controller at each level of each disturbance: stress.md/.csv/.png",
    "reproduce": "every table of the paper into experiments/results/paper.md",
    "compare": "compare run or sweep directories: compare.md/.csv/.png/.rrd",
    "view": "open the .rrd recordings of a run directory in the rerun viewer",
}
USAGE = "\n".join(
    [
        "usage: rlctl COMMAND [hydra overrides]   (rlctl COMMAND --help: its options)",
        "",
        *[f"  {name:<11} {line}" for name, line in SUMMARIES.items()],
    ]
)


@contextlib.contextmanager
def _argv(argv: list[str]):
    """Hydra reads ``sys.argv``: present it the command's own, and restore it afterwards."""
    saved = sys.argv
    sys.argv = argv
    try:
        yield
    finally:
        sys.argv = saved


def _print_to_pipe(text: str) -> None:
    """Print ``text``; a reader that stops early (``rlctl train --help | head``) is not an
    error worth a traceback (Python's documented SIGPIPE handling)."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def _quiet_torchrl_info() -> None:
    """TorchRL logs INFO lines to stdout that a user cannot act on ("Initialized
    LazyTensorStorage ..."): keep its warnings only, here and in the workers it starts
    (``RL_LOGGING_LEVEL``, TorchRL's own switch; a level the user set is kept)."""
    level = os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")
    logging.getLogger("torchrl").setLevel(level)


def main(argv: list[str] | None = None) -> None:
    """Dispatch ``rlctl <command>``; ``argv`` excludes the program name (default: ``sys.argv[1:]``).

    Exits with status 2 and the usage on an unknown command, with a hint on a renamed key.
    """
    args = sys.argv[1:] if argv is None else list(argv)
    _quiet_torchrl_info()
    if args in (["--help"], ["-h"]):
        _print_to_pipe(USAGE)
        return
    if args and args[0] in PLAIN_COMMANDS:
        PLAIN_COMMANDS[args[0]](args[1:])
        return
    if not args or args[0] not in COMMANDS:
        print(USAGE, file=sys.stderr)
        raise SystemExit(2)
    command, rest = args[0], args[1:]
    user_errors(command)(check_renamed)(rest)
    user_errors(command)(check_optional_groups)(command, rest)
    if {"--help", "-h"} & set(rest):  # with overrides: the defaults they give (experiment=)
        overrides = [a for a in rest if not a.startswith("-")]  # -m, --quick: not keys
        # the help reads the schemas (torch): imported for --help only
        from rlctl.apps.help import command_help

        _print_to_pipe(user_errors(command)(command_help)(command, SUMMARIES[command], overrides))
        return
    if command == "reproduce":  # the documented short form
        rest = ["quick=true" if a == "--quick" else a for a in rest]
    # the schemas import torch: not needed by the usage, a typo or a renamed key
    from rlctl.schema.store import register_schemas

    register_schemas()
    rest = user_errors(command)(preflight)(command, rest)
    user_errors(command)(lock_run_dir)(rest)
    if {"-m", "--multirun"} & set(rest):
        mark_swept_keys([a for a in rest if not a.startswith("-")])
    with _argv([f"rlctl {command}", *rest]):
        COMMANDS[command]()


if __name__ == "__main__":
    main()
