"""The one interface every scheduler backend implements (see backends/__init__.py): a backend
is handed `Tasks`, whatever they do (a build's shards, a catalog's chunks), and knows nothing
of shards or chunks; what a task does is its command line."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

DEFAULT_TIME_S = 4 * 3600.0  # a task's time limit where none is asked nor given by the work


@dataclass
class Tasks:
    """One array of scheduler tasks, every one running the same scenegen command; task k
    does `indices[k]` (the scheduler's index variable, mapped through TASK_LIST_ENV where
    `indices` is not every index). What `submit` (shards) and `models ingest --backend`
    (catalog chunks) both build and hand to `BACKENDS[name].submit`.

    `what`: what one task does, for the job's name and messages ("shard", "chunk");
    `argv`: scenegen's arguments in every task; `total`: how many the work has (fewer
    `indices`: a retry of some); `time_limit_s`: the limit asked (--time, in seconds; inf:
    none), else `deadline_s` (the work's own bound, e.g. the shard time limit plus a grace)
    where the backend uses one, else DEFAULT_TIME_S; `env`: more variables every task
    gets; `device`: the render device a task needs GPUs of (with `gpus_per_task`);
    `run_here(tasks) -> exit code`: how the local backend runs them in this process;
    `args`: the parsed command line (each backend's own flags); `tag`: what names the
    job and its logs apart from a build's shards ("ingest")."""

    out: Path
    what: str
    argv: list[str]
    indices: list[int]
    total: int
    time_limit_s: float | None = None
    deadline_s: float | None = None
    cpus_per_task: int = 2
    gpus_per_task: int = 0
    max_parallel: int | None = None
    scenegen: str | None = None
    env: dict[str, str] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)
    device: str = "CPU"
    run_here: Callable[[Tasks], int] | None = None
    args: argparse.Namespace = field(default_factory=argparse.Namespace)
    tag: str = ""  # names the job and its logs beside a build's ("ingest": scenegen-ingest)

    def every(self) -> bool:
        """Whether the tasks are every index of the work, in order."""
        return sorted(self.indices) == list(range(self.total))


class Backend:
    name: str = ""
    about: str = ""  # one line for `scenegen submit --help`
    index_env: tuple[str, ...] = ()  # the variables the scheduler sets to a task's index
    threads_env: tuple[str, ...] = ()  # the variables it sets to a task's CPUs
    job_env: dict[str, str] = {}  # variable -> record field: the job ids a task records
    templates: tuple[str, ...] = ()  # its files in render_jobs/ (the wheel carries them)
    gpus: bool = True  # whether it takes --gpus-per-task
    queued: bool = True  # a scheduler's queue, whose tasks run under a time limit (local: no)
    # what `scenegen submit`'s shared flags mean to it, for their help (flag -> its words)
    means: dict[str, str] = {}
    extra: str | None = None  # the scenegen extra it needs on the submitting machine

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Its own flags (on `scenegen submit` and `models ingest`, named for it in their
        help)."""

    def check_arguments(self, args: argparse.Namespace) -> None:
        """Refuse its own flags' values that cannot work (UsageError naming the flag),
        before anything is written or sent."""

    def time_limit_s(self, tasks: Tasks) -> float:
        """The limit its tasks run under: the one asked, else the backend's default."""
        return tasks.time_limit_s if tasks.time_limit_s is not None else DEFAULT_TIME_S

    def submit(self, tasks: Tasks, dry_run: bool) -> int:
        """Submit the tasks, or with `dry_run` print what would be submitted and write
        nothing; prints what it did and the next command; returns the exit code."""
        raise NotImplementedError

    def job_ids(self, env=None) -> dict[str, str]:
        """The job ids of the task this process runs in, as its records hold them."""
        env = os.environ if env is None else env
        return {name: env[var] for var, name in self.job_env.items() if env.get(var)}
