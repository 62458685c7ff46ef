"""The interface every scheduler backend implements (see backends/__init__.py)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Job:
    """What `scenegen submit` hands a backend: the planned folder, its plan, the shards to
    run, the options every backend shares, and the parsed arguments (its own flags)."""

    out: Path
    plan: dict
    indices: list[int]
    max_parallel: int | None
    cpus_per_task: int
    gpus_per_task: int
    # a task's time limit in SLURM's forms (submit.slurm_seconds); None: the backend's default
    time_limit: str | None
    scenegen: str | None  # the command tasks run; None: this scenegen
    args: argparse.Namespace


class Backend:
    name: str = ""
    about: str = ""  # one line for `scenegen submit --help`
    index_env: tuple[str, ...] = ()  # the variables the scheduler sets to a task's index
    threads_env: tuple[str, ...] = ()  # the variables it sets to a task's CPUs
    templates: tuple[str, ...] = ()  # its files in render_jobs/ (the wheel carries them)
    gpus: bool = True  # whether it takes --gpus-per-task
    extra: str | None = None  # the scenegen extra it needs on the submitting machine

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Its own flags on `scenegen submit` (named for it in their help)."""

    def submit(self, job: Job, dry_run: bool) -> int:
        """Submit the job, or with `dry_run` print what would be submitted and write nothing;
        prints what it did and the next command; returns the exit code."""
        raise NotImplementedError
