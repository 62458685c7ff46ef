"""The errors scenegen raises on purpose, under one base, and the exit codes they map to.

Every message is one line that names the file or field and, where there is one, the fix.
The CLI turns them into exit codes in one place (`cli.main`):

    0  everything asked for was done
    1  the run finished, but some scenes, shards or files failed (the summary lists them)
    2  the run could not start (bad argument, config, input folder or output folder)
"""

from __future__ import annotations

EXIT_OK, EXIT_PARTIAL, EXIT_CANNOT_START = 0, 1, 2


class ScenegenError(Exception):
    """Base of every error scenegen raises on purpose; str() is the one-line message."""

    exit_code = EXIT_CANNOT_START


class ConfigError(ScenegenError, ValueError):
    """A config file, override or flag that cannot be applied; says which and why."""


class UsageError(ScenegenError):
    """A command-line argument that cannot work (a folder that is a file, no CAD files...)."""


class ModelLoadError(ScenegenError):
    """A model file that cannot be used; str() names the file and the reason."""

    def __init__(self, path, reason: str):
        self.path, self.reason = path, reason
        super().__init__(f"{path}: {reason}")


class GeometryError(ScenegenError, ValueError):
    """Geometry that cannot become a usable model; the message is the reason."""


class DamagedFileError(ScenegenError):
    """A file of a dataset (a shard, the manifest, the plan) whose bytes are not what was
    written; the message names the file (and the row group of a shard) and the fix."""


class StaleShardError(DamagedFileError):
    """A complete shard built from another config or catalog than the dataset's now; the
    message names the shard, what changed and the fix (re-run the build: it rebuilds it)."""


class BuildError(ScenegenError, RuntimeError):
    """A build that cannot start; the message says why and what to do."""


class PlanChangedError(ScenegenError):
    """A run whose folder was re-planned under it (another config's plan.json): it stops
    and says so (exit 1), never reporting another config's shards as its own."""

    exit_code = EXIT_PARTIAL


def one_line(message: str, limit: int = 300) -> str:
    """The first line of an error message, at most `limit` characters (records, summaries)."""
    lines = str(message).strip().splitlines()
    return lines[0][:limit] if lines else ""


def device_missing(device: str, found) -> ConfigError:
    """The error for a render.device that Cycles does not find here."""
    return ConfigError(f"render.device={device}: Cycles finds no {device} device on this machine "
                       f"(it has: {', '.join(found)}); use render.device=CPU or run where a "
                       f"{device} GPU and its driver are present")
