"""SLURM: an sbatch array script, one array task per shard, submitted with `sbatch --parsable`."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

from ... import resources
from ...errors import EXIT_OK, BuildError, UsageError
from ...store import paths
from .. import records
from .. import submit as common
from ..plan import read_plan
from .base import Backend, Job

TEMPLATE = "slurm_array.sbatch"
DEFAULT_TIME = "04:00:00"


class Slurm(Backend):
    name = "slurm"
    about = "an sbatch array (one task per shard)"
    index_env = ("SLURM_ARRAY_TASK_ID",)
    threads_env = ("SLURM_CPUS_PER_TASK",)
    templates = (TEMPLATE,)

    def add_arguments(self, parser) -> None:
        parser.add_argument("--partition", help="slurm: the partition")
        parser.add_argument("--sbatch-arg", action="append", metavar="ARG",
                            help="slurm: an extra #SBATCH line, e.g. --sbatch-arg=--account=abc; "
                                 "repeatable")
        parser.add_argument("--template", type=Path,
                            help=f"slurm: an edited copy of render_jobs/{TEMPLATE}")

    def submit(self, job: Job, dry_run: bool) -> int:
        from ..cost import no_estimate, shard_over_limit
        from ..plan import plan_config

        a, plan = job.args, job.plan
        limit = job.time_limit or DEFAULT_TIME
        longest = max(s["scenes"][1] - s["scenes"][0] for s in plan["shards"])
        cfg = plan_config(plan)
        # a shard's time on what each task gets: its GPUs if it asks for them, else its CPUs
        warning = shard_over_limit(cfg, longest, job.gpus_per_task or job.cpus_per_task, limit)
        if warning:
            print(f"warning: {warning}", file=sys.stderr)
        why = no_estimate(cfg) if cfg.render.resolved().device != "CPU" else None
        if why:
            print(f"note: --time {limit} is not checked against an estimate: {why}",
                  file=sys.stderr)
        text = script(job.out, job.indices, partition=a.partition, max_parallel=job.max_parallel,
                      time_limit=limit, cpus_per_task=job.cpus_per_task, scenegen=job.scenegen,
                      extra=a.sbatch_arg, template=a.template, gpus_per_task=job.gpus_per_task)
        if dry_run:
            print(text, end="")
            return EXIT_OK
        job_id, path = sbatch(job.out, text)
        print(f"slurm: submitted job {job_id} ({len(job.indices)} shards, array "
              f"{common.array_spec(job.indices, job.max_parallel)}): {path}")
        print(f"next: scenegen status {job.out}; when it finishes, scenegen finalize {job.out}")
        return EXIT_OK


def script(out: Path, indices: list[int], *, partition: str | None = None,
           max_parallel: int | None = None, time_limit: str = DEFAULT_TIME,
           cpus_per_task: int = 2, scenegen: str | None = None, job_name: str = "scenegen",
           extra: list[str] | None = None, template: Path | None = None,
           gpus_per_task: int = 0) -> str:
    """The sbatch script of shards `indices`, from the template's @FIELD@s."""
    if not indices:
        raise UsageError("no shard to submit")
    common.time_limit_s(time_limit)
    if template is not None and not Path(template).is_file():
        raise UsageError(f"--template {template}: no such file (the default is "
                         f"render_jobs/{TEMPLATE}; copy it to change it)")
    text = (Path(template).read_text() if template
            else resources.path(resources.RENDER_JOBS, TEMPLATE).read_text())
    lines = [f"#SBATCH --partition={partition}"] if partition else []
    if gpus_per_task:  # one task per array element, with its own GPUs (CUDA_VISIBLE_DEVICES)
        lines += ["#SBATCH --ntasks=1", f"#SBATCH --gpus-per-task={int(gpus_per_task)}"]
    lines += [f"#SBATCH {e}" for e in extra or []]
    fields = {"JOB_NAME": job_name, "ARRAY": common.array_spec(indices, max_parallel),
              "CPUS": str(int(cpus_per_task)), "TIME": time_limit,
              "LOGS": shlex.quote(str((out / paths.LOGS).resolve())),
              "EXTRA_SBATCH": "\n".join(lines), "SCENEGEN": scenegen or common.scenegen_command(),
              "OUT": shlex.quote(str(out.resolve())),
              "CONFIG_HASH": read_plan(out)["config_hash"]}
    for k, v in fields.items():
        text = text.replace(f"@{k}@", v)
    left = re.findall(r"@[A-Z_]+@", text)
    if left:
        raise UsageError(f"template {template}: unknown fields {sorted(set(left))}")
    return text


def sbatch(out: Path, text: str, exe_name: str = "sbatch") -> tuple[str, Path]:
    """Write the script to OUT/jobs/ and submit it; returns (job id, script path)."""
    exe = shutil.which(exe_name)
    if exe is None:
        raise UsageError(f"{exe_name}: not found on PATH; run submit on a SLURM login node, or "
                         f"give --backend k8s or local")
    jobs = out / paths.JOBS
    jobs.mkdir(parents=True, exist_ok=True)
    (out / paths.LOGS).mkdir(parents=True, exist_ok=True)
    path = jobs / f"slurm-{time.strftime('%Y%m%d-%H%M%S')}.sbatch"
    path.write_text(text)
    path.chmod(0o755)
    res = subprocess.run([exe, "--parsable", str(path)], capture_output=True, text=True)
    if res.returncode != 0:
        raise BuildError(f"sbatch {path} failed ({res.returncode}): "
                         f"{(res.stderr or res.stdout).strip()[:500]}")
    job_id = res.stdout.strip().split(";")[0]
    common.log_submission(out, {"backend": "slurm", "job_id": job_id, "script": str(path),
                                "submitted": records.now()})
    return job_id, path
