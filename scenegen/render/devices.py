"""Which compute devices a render process uses, and one GPU per worker on a GPU node.

`render.device` names a Cycles backend (CPU, CUDA, OPTIX, HIP, METAL, ONEAPI). The devices of
a GPU backend are numbered in the order Cycles lists them (0, 1, ...; `available_devices` in
render/cycles_setup.py asks it). A render process enables exactly the devices it is given
(`RunOptions.gpus`: `run-shard --gpus`, or SCENEGEN_GPUS, which `build` sets per worker);
given none, every device of the backend it can see, so a scheduler that hands a task its
GPUs (SLURM and Kubernetes set CUDA_VISIBLE_DEVICES) decides which those are.

`build` on a GPU node runs one worker per GPU, each with exactly one (`--gpus 0,2,3` picks
them; `--workers N` is N workers on the node, dealt round-robin over the GPUs). BlenderProc's
maintainers advise one render process per GPU: several GPUs on one render pay off only for
large frames, and a frame here is 640 x 480.

No Blender here: the device list is handed in.
"""

from __future__ import annotations

import os

from ..errors import ConfigError, UsageError

GPUS_ENV = "SCENEGEN_GPUS"  # "0" or "0,2": the Cycles device indices this process uses


def parse_gpus(text: str, source: str = "--gpus") -> tuple[int, ...]:
    """"0,2,3" -> (0, 2, 3): device indices, each once."""
    try:
        gpus = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise UsageError(f"{source} {text!r}: expected GPU indices separated by commas "
                         f"(0,2,3)") from None
    if not gpus or min(gpus) < 0 or len(set(gpus)) != len(gpus):
        raise UsageError(f"{source} {text!r}: expected GPU indices 0 or more, each once "
                         f"(0,2,3)")
    return gpus


def gpus_from_env(env: dict | None = None) -> tuple[int, ...] | None:
    """The devices SCENEGEN_GPUS gives this process, None when it is unset."""
    env = os.environ if env is None else env
    text = env.get(GPUS_ENV, "").strip()
    return parse_gpus(text, GPUS_ENV) if text else None


def listing(device: str, names: list[str]) -> str:
    """"0: NVIDIA H100, 1: NVIDIA H100" (what an error shows)."""
    return ", ".join(f"{i}: {n}" for i, n in enumerate(names)) or f"no {device} device"


def chosen(device: str, names: list[str], gpus: tuple[int, ...] | None) -> tuple[int, ...]:
    """`gpus`, or every device Cycles lists for this backend when None; an index it does not
    list is refused, naming what it lists."""
    if gpus is None:
        return tuple(range(len(names)))
    bad = [g for g in gpus if g >= len(names)]
    if bad:
        raise ConfigError(f"GPU {', '.join(map(str, bad))} of render.device={device}: Cycles "
                          f"lists {len(names)} {device} device(s) here ({listing(device, names)}); "
                          f"give --gpus with indices from that list")
    return gpus


def worker_devices(device: str, names: list[str], gpus: tuple[int, ...] | None,
                   workers: int | None, given_by: str = "--gpus") -> list[tuple[int, ...]]:
    """The devices of each local worker: one GPU each, `gpus` (default: every device Cycles
    lists) dealt round-robin over `workers` (default: one per GPU). `given_by`: where `gpus`
    came from, as a refusal names it (--gpus, or SCENEGEN_GPUS)."""
    if device == "CPU":
        if gpus is not None:
            raise UsageError(f"{given_by} {','.join(map(str, gpus))}: render.device is CPU; set "
                             f"render.device to the GPU backend (--set render.device=OPTIX, "
                             f"CUDA, HIP, METAL or ONEAPI)")
        return []
    gpus = chosen(device, names, gpus)
    if not gpus:
        raise ConfigError(f"render.device={device}: Cycles lists no {device} device here")
    n = workers if workers is not None else len(gpus)
    return [(gpus[k % len(gpus)],) for k in range(n)]


def enable(prefs, device: str, gpus: tuple[int, ...] | None) -> list[str]:
    """Enable exactly `gpus` (default: all) of the backend's devices in Cycles' preferences
    (`prefs`: the cycles add-on's preferences, after get_devices) and nothing else, the CPU
    included (no hybrid rendering); the names enabled."""
    listed = [d for d in prefs.devices if d.type == device]
    gpus = chosen(device, [d.name for d in listed], gpus)
    for d in prefs.devices:
        d.use = False
    for g in gpus:
        listed[g].use = True
    return [listed[g].name for g in gpus]
