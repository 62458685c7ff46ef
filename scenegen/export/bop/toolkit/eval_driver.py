"""Run by the BOP toolkit's own Python (`scenegen export bop-eval`): registers a scenegen
export in bop_toolkit_lib.dataset_params (its loader's `register`, as the two printed lines
would at the end of that file), then runs each of the toolkit's scripts unedited, in turn,
as `python SCRIPT ARGS...` would. It never imports scenegen (the toolkit's Python need not
have it).

    python eval_driver.py COMMANDS.json EXPORT/bop_dataset_params.py [...]

COMMANDS.json: [[script path, [argument, ...]], ...]. Every export named is registered.
"""

import json
import runpy
import sys


def main(commands: str, params: list[str]) -> None:
    from bop_toolkit_lib import dataset_params

    for path in params:
        runpy.run_path(path)["register"](vars(dataset_params))
    with open(commands) as f:
        todo = json.load(f)
    for k, (script, args) in enumerate(todo):
        print(f"[{k + 1}/{len(todo)}] {script} {' '.join(args)}", flush=True)
        sys.argv = [script, *args]
        try:
            runpy.run_path(script, run_name="__main__")
        except SystemExit as stop:
            if stop.code not in (None, 0):
                raise RuntimeError(f"{script} exited with {stop.code}") from None


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
