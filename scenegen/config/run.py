"""How a run goes, not what it makes: `RunOptions`, built where a run starts and carried to
the renderer; nothing of it is in the config or its hash."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .presets import RenderPreset


@dataclass(frozen=True)
class RunOptions:
    """How this run goes, not what it makes: none of it is in the config or its hash. Built
    once where a run starts (the CLI, a pool worker) and carried whole down to the renderer.

    `threads`: Cycles threads for this process (a scheduler's CPUs per task); None keeps the
    preset's. `passes_dir`: keep every render's pass EXR there (`--keep-frames`, debugging).
    `progress_bars`: draw progress bars on the terminal. `on_scene`: called after each scene
    of a shard with {"samples": crop rows, "failed": 0 or 1} (what feeds the local pool's bar).
    `gpus`: the devices of render.device's GPU backend this process renders on, by Cycles'
    index (render/devices.py); None: every one it lists. `gpus_from`: where they were given
    (the flag or the environment variable an error names). `accept_environment`: build
    shards in another environment than the plan's (`--accept-environment`).
    """

    threads: int | None = None
    passes_dir: Path | None = None
    progress_bars: bool = True
    on_scene: Callable[[dict], None] | None = None
    gpus: tuple[int, ...] | None = None
    gpus_from: str = "--gpus"
    # build shards in another environment (package versions, CPU kernels) than the plan's:
    # their pixels may differ (environment.py); each shard records the one it was built in
    accept_environment: bool = False

    def preset(self, preset: RenderPreset) -> RenderPreset:
        """`preset` with this run's threads (a copy; the config's preset is left alone)."""
        return dataclasses.replace(preset, threads=int(self.threads)) if self.threads else preset
