"""Hand symmetry labels (`--labels FILE`): read, every entry checked, and the labels that
match no file listed with the closest names."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import ModelLoadError
from ..posemath import symmetry

LABELS_FORMAT = ('{"models": {"part.stl": {"sym_orders": [2, 2, 6]}}} (manifests/README.md; '
                 'manifests/demo_symmetry_labels.json)')


def load_labels(path: Path | None) -> dict[str, dict]:
    """Hand symmetry labels keyed by path relative to the models folder, every entry checked
    (ModelLoadError naming the file, the entry and what is wrong): `sym_orders` three orders
    (0 or "inf" infinite) of a closed rotation group, `source_to_symmetry` 16 numbers."""
    if path is None:
        return {}
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ModelLoadError(path, "no such labels file (--labels)") from None
    except IsADirectoryError:
        raise ModelLoadError(path, "is a folder; --labels takes a JSON file") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise ModelLoadError(path, f"not valid JSON ({str(exc)[:80]}); the format is "
                                   f"{LABELS_FORMAT}") from None
    models = doc.get("models", doc) if isinstance(doc, dict) else None
    if not isinstance(models, dict):
        raise ModelLoadError(path, f"not a labels file (a JSON object of models); the format is "
                                   f"{LABELS_FORMAT}")
    out = {}
    for key, entry in models.items():
        if key == "about" and isinstance(entry, str):
            continue  # the free-text note of a file without a "models" level
        out[key] = _checked_label(path, key, entry)
    return out


def _checked_label(path: Path, key: str, entry) -> dict:
    def bad(what: str) -> ModelLoadError:
        return ModelLoadError(path, f"label {key!r}: {what}; the format is {LABELS_FORMAT}")

    if not isinstance(entry, dict):
        raise bad("not an object")
    if "sym_orders" in entry:
        orders = entry["sym_orders"]
        if not (isinstance(orders, list) and len(orders) == 3):
            raise bad(f"sym_orders {orders!r} is not three orders (X, Y, Z)")
        try:
            ints = symmetry.orders_to_ints(orders)
            symmetry.group(ints)
        except (TypeError, ValueError) as exc:
            raise bad(f"sym_orders {orders!r}: {str(exc)[:160]}") from None
        if any(o < 0 for o in ints):
            raise bad(f"sym_orders {orders!r}: orders are >= 1, or 0 / \"inf\" for infinite")
    if "source_to_symmetry" in entry:
        m = entry["source_to_symmetry"]
        if not (isinstance(m, list) and len(m) == 16
                and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                        and math.isfinite(v) for v in m)):
            raise bad("source_to_symmetry is not 16 finite numbers (4x4, row-major)")
    return entry


def unmatched_labels(hand: dict, rels: list[str]) -> list[str]:
    """One line per label that matches no file, with the closest file names."""
    import difflib

    have = set(rels)
    lines = []
    for key in sorted(set(hand) - have):
        close = difflib.get_close_matches(key, rels, n=3, cutoff=0.5)
        lines.append(f"{key}" + (f" (closest: {', '.join(close)})" if close else ""))
    return lines
