"""SLURM: an sbatch array script from render_jobs/slurm_array.sbatch, one array task per
index, submitted with `sbatch --parsable`."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import time
from pathlib import Path

from ... import resources
from ...errors import EXIT_OK, BuildError, UsageError
from ...store import paths
from . import common
from .base import Backend, Tasks

TEMPLATE = "slurm_array.sbatch"


class Slurm(Backend):
    name = "slurm"
    about = "an sbatch array (one task per shard or chunk)"
    index_env = ("SLURM_ARRAY_TASK_ID",)
    threads_env = ("SLURM_CPUS_PER_TASK",)
    job_env = {"SLURM_JOB_ID": "slurm_job_id", "SLURM_ARRAY_JOB_ID": "slurm_array_job_id",
               "SLURM_ARRAY_TASK_ID": "slurm_array_task_id"}
    templates = (TEMPLATE,)
    means = {"max-parallel": "%M", "gpus-per-task": "--gpus-per-task",
             "time": "--time, default 04:00:00"}

    def add_arguments(self, parser) -> None:
        parser.add_argument("--partition", help="slurm: the partition")
        parser.add_argument("--sbatch-arg", action="append", metavar="ARG",
                            help="slurm: an extra #SBATCH line, e.g. --sbatch-arg=--account=abc; "
                                 "repeatable")
        parser.add_argument("--template", type=Path,
                            help=f"slurm: an edited copy of render_jobs/{TEMPLATE}")

    def submit(self, tasks: Tasks, dry_run: bool) -> int:
        a = tasks.args
        text = script(tasks, self.time_limit_s(tasks), partition=getattr(a, "partition", None),
                      extra=getattr(a, "sbatch_arg", None), template=getattr(a, "template", None))
        if dry_run:
            print(text, end="")
            return EXIT_OK
        job_id, path = sbatch(tasks.out, text)
        print(f"slurm: submitted job {job_id} ({len(tasks.indices)} {tasks.what}s, array "
              f"{common.array_spec(tasks.indices, tasks.max_parallel)}): {path}")
        return EXIT_OK


def script(tasks: Tasks, limit_s: float, *, partition: str | None = None,
           extra: list[str] | None = None, template: Path | None = None) -> str:
    """The sbatch script of `tasks` under a limit of `limit_s` seconds, from the template's
    @FIELD@s."""
    if not tasks.indices:
        raise UsageError(f"no {tasks.what} to submit")
    if template is not None and not Path(template).is_file():
        raise UsageError(f"--template {template}: no such file (the default is "
                         f"render_jobs/{TEMPLATE}; copy it to change it)")
    text = (Path(template).read_text() if template
            else resources.path(resources.RENDER_JOBS, TEMPLATE).read_text())
    lines = [f"#SBATCH --partition={partition}"] if partition else []
    if tasks.gpus_per_task:  # one task per array element, with its own GPUs
        lines += ["#SBATCH --ntasks=1", f"#SBATCH --gpus-per-task={int(tasks.gpus_per_task)}"]
    lines += [f"#SBATCH {e}" for e in extra or []]
    tag = f"-{tasks.tag}" if tasks.tag else ""
    fields = {"WHAT": tasks.what, "JOB_NAME": f"scenegen{tag}",
              "ARRAY": common.array_spec(tasks.indices, tasks.max_parallel),
              "CPUS": str(int(tasks.cpus_per_task)), "TIME": common.slurm_time(limit_s),
              "LOGS": shlex.quote(str((tasks.out / paths.LOGS).resolve())),
              "LOG_NAME": f"slurm{tag}", "EXTRA_SBATCH": "\n".join(lines),
              "EXPORTS": "\n".join(f"export {k}={shlex.quote(v)}" for k, v in tasks.env.items()),
              "SCENEGEN": tasks.scenegen or common.scenegen_command(),
              "ARGS": " ".join(shlex.quote(str(a)) for a in tasks.argv)}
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
        raise UsageError(f"{exe_name}: not found on PATH; run this on a SLURM login node, or "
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
    common.log_submission(out, {"backend": "slurm", "job_id": job_id, "script": str(path)})
    return job_id, path
