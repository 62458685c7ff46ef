"""The package's boundaries, its schema document, and an installed wheel's data files."""

import ast
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from scenegen import resources
from scenegen.store import schema

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "scenegen"
# heavy dependency -> the only modules (relative to scenegen/) allowed to import it
IMPORT_RULES = {
    "bpy": {"render/blender.py", "render/materials.py"},
    "mathutils": {"render/camera.py", "render/lights.py"},  # (Blender's: matrices, aiming)
    "pybullet": {"bullet.py"},
    "pyarrow": {"store/parquet.py", "store/remote.py"},  # (remote: its filesystems)
    "matplotlib": {"qa/plots.py"},
    "torch": {"learn/network.py", "learn/regress.py", "dataset/loader.py"},
}


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_heavy_dependencies_are_imported_only_in_their_module():
    offenders = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).as_posix()
        for dep in imported_modules(path) & set(IMPORT_RULES):
            if rel not in IMPORT_RULES[dep]:
                offenders.append(f"{rel} imports {dep}")
    assert not offenders, offenders


def _package_imports(path: Path, root: Path = PKG) -> set[str]:
    """The top-level units of scenegen (a package or a module) that `path` imports, lazy
    imports inside functions included; its own unit left out."""
    rel = path.relative_to(root).parts
    own, pkg = (rel[0] if len(rel) > 1 else rel[0][:-3]), list(rel[:-1])
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = pkg[:len(pkg) - node.level + 1]
            mod = base + (node.module.split(".") if node.module else [])
            found |= {mod[0]} if mod else {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("scenegen."):
            found.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[1] for a in node.names if a.name.startswith("scenegen.")}
    return found - {own, "__version__", "LAYERS"}


def _back_imports(root: Path, layers) -> list[str]:
    """Every import in the package at `root` that does not run down `layers`."""
    floor = {u: i for i, units in enumerate(layers) for u in units}
    back = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).parts
        if rel == ("__init__.py",):
            continue
        own = rel[0] if len(rel) > 1 else rel[0][:-3]
        for dep in sorted(_package_imports(path, root)):
            if floor.get(own) is None or floor.get(dep, 1 << 30) >= floor[own]:
                back.append(f"{path.relative_to(root).as_posix()} imports {dep} "
                            f"(floor {floor.get(dep)}, its own {floor.get(own)})")
    return back


def test_imports_run_down_the_floors_only():
    """scenegen.LAYERS: a unit imports only units on lower floors; every unit has a floor."""
    import scenegen

    floor = {u for units in scenegen.LAYERS for u in units}
    units = {p.name if p.is_dir() else p.stem for p in PKG.iterdir()
             if (p.is_dir() and (p / "__init__.py").exists())
             or (p.suffix == ".py" and p.stem != "__init__")}
    assert units <= floor, f"give these a floor in scenegen.LAYERS: {units - floor}"
    back = _back_imports(PKG, scenegen.LAYERS)
    assert not back, back


def test_floor_check_sees_a_lazy_back_import(tmp_path):
    """The check catches an import hidden inside a function, and passes the same import
    going down."""
    (tmp_path / "scene").mkdir()
    (tmp_path / "pipeline").mkdir()
    (tmp_path / "scene" / "probe.py").write_text(
        "import numpy\n\ndef f():\n    from ..pipeline import plan\n    return plan\n")
    (tmp_path / "pipeline" / "probe.py").write_text("from ..scene import probe\n")
    layers = (("scene",), ("pipeline",))
    assert _back_imports(tmp_path, layers) == ["scene/probe.py imports pipeline (floor 1, its own 0)"]
    assert _back_imports(tmp_path, layers[::-1]) == [
        "pipeline/probe.py imports scene (floor 1, its own 0)"]


def test_package_imports_without_blender_pybullet_or_pyarrow():
    code = ("import sys, scenegen, scenegen.cli, scenegen.catalog, scenegen.scene, "
            "scenegen.crops.rows, scenegen.posemath.labels, scenegen.appearance.library, "
            "scenegen.render.convert, scenegen.pipeline; "
            "bad = [m for m in ('bpy', 'pybullet', 'pyarrow', 'matplotlib') if m in sys.modules];"
            "print(bad); sys.exit(1 if bad else 0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_importing_the_reader_pulls_in_no_pipeline_dependency():
    """What `pip install scenegen` without extras gives: the reader, codecs, pose math, CLI."""
    code = ("import sys, scenegen, scenegen.dataset, scenegen.store.images, scenegen.posemath.labels, "
            "scenegen.pipeline.status, scenegen.cli; "
            "bad = [m for m in ('bpy', 'pybullet', 'trimesh', 'cascadio', 'OCC', 'gmsh', 'cv2', "
            "'matplotlib', 'OpenEXR') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_schema_document_is_the_printout_of_the_schema_module():
    doc = (ROOT / "docs" / "SCHEMA.md").read_text()
    start = "<!-- tables: python -m scenegen.store.schema -->\n"
    body = doc[doc.index(start) + len(start):doc.index("<!-- end tables")]
    assert body == schema.schema_markdown(), "regenerate docs/SCHEMA.md: python -m scenegen.store.schema"


def test_the_docs_name_the_schema_version_the_code_writes():
    """SCHEMA.md's title, the README's "builds write schema N" and the table rows (a bare `|`
    inside a cell would split it) follow store/schema.py."""
    import re

    doc = (ROOT / "docs" / "SCHEMA.md").read_text()
    assert doc.splitlines()[0] == f"# scenegen output schema (version {schema.SCHEMA_VERSION})"
    readme = (ROOT / "README.md").read_text()
    named = re.findall(r"builds write\s+schema\s+(\d+)", readme)
    assert named and set(named) == {schema.SCHEMA_VERSION}, named
    rows = [r for r in schema.schema_markdown().splitlines() if r.startswith("| `")]
    assert rows and all(len(re.split(r"(?<!\\)\|", r)) == 5 for r in rows)


def test_label_fields_are_the_crop_columns_without_images():
    names = [c[0] for c in schema.CROP_COLUMNS]
    assert set(schema.LABEL_FIELDS) | set(schema.IMAGE_COLUMNS) == set(names)
    assert not set(schema.LABEL_FIELDS) & set(schema.IMAGE_COLUMNS)


@pytest.mark.slow
def test_wheel_carries_every_data_file_the_code_loads(tmp_path):
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                          "-q", "-w", str(tmp_path), str(ROOT)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    (wheel,) = tmp_path.glob("scenegen-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for package, files in resources.FILES.items():
        folder = package.replace(".", "/")
        for f in files:
            assert f"{folder}/{f}" in names, f"{folder}/{f} missing from {wheel.name}"
    modules = {p.relative_to(ROOT).as_posix() for p in PKG.rglob("*.py")
               if "__pycache__" not in p.parts}
    assert not modules - names, f"modules missing from the wheel: {sorted(modules - names)}"
    for f in (ROOT / "render_jobs").iterdir():  # every scheduler template, whatever its extension
        if f.is_file() and f.suffix != ".pyc":
            assert f"scenegen/resources/render_jobs/{f.name}" in names, f.name
    from scenegen.pipeline.backends import BACKENDS

    for backend in BACKENDS.values():  # and every template a backend names
        for f in backend.templates:
            assert f"scenegen/resources/render_jobs/{f}" in names, (backend.name, f)
    demo = {n for n in names if n.startswith("scenegen/catalog/demo_models/") and n.endswith(".ply")}
    assert len(demo) == len(list((PKG / "catalog" / "demo_models").glob("*.ply"))) >= 10
    for package, files in resources.FILES.items():  # and the code finds them where they are
        for f in files:
            assert resources.path(package, f).is_file()


def test_the_readme_states_the_symmetry_rule_with_the_config_numbers():
    from scenegen.config import CatalogConfig

    readme = (ROOT / "README.md").read_text().replace("\n", " ")
    c = CatalogConfig()
    assert (f"at most {c.symmetry_outlier_fraction * 100:g}% of the surface "
            f"(`symmetry_outlier_fraction`) moves farther than {c.symmetry_tolerance * 100:g}% "
            f"of the model's diameter") in readme
    assert (f"moves farther than {c.symmetry_outlier_max_move * 100:g}% of the diameter "
            f"(`symmetry_outlier_max_move`)") in readme


def _module_of(path: Path, root: Path = PKG) -> str:
    rel = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(rel[:-1] if rel[-1] == "__init__" else rel)


def _module_imports(path: Path, modules: set[str], root: Path = PKG) -> set[str]:
    """The modules of the package that `path` imports (lazy imports inside functions
    included; `from . import x` resolved to module x where x is one)."""
    me = _module_of(path, root)
    pkg = me.split(".") if path.name == "__init__.py" else me.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = pkg[:len(pkg) - node.level + 1] if node.level > 1 else pkg
            mod = ".".join(base + (node.module.split(".") if node.module else []))
            names = [f"{mod}.{a.name}".lstrip(".") for a in node.names]
            hits = [n for n in names if n in modules]
            found |= set(hits) if hits else ({mod} & modules)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("scenegen."):
            mod = node.module.removeprefix("scenegen.")
            names = [f"{mod}.{a.name}" for a in node.names]
            hits = [n for n in names if n in modules]
            found |= set(hits) if hits else ({mod} & modules)
        elif isinstance(node, ast.Import):
            found |= {a.name.removeprefix("scenegen.") for a in node.names} & modules
    return found - {me}


def import_cycles(root: Path = PKG) -> list[list[str]]:
    """Every circle of imports between the package's modules (Tarjan's strongly connected
    components of more than one module; lazy imports count: a circle through a function's
    import still ties the two modules together)."""
    paths = {_module_of(p, root): p for p in sorted(root.rglob("*.py"))}
    modules = set(paths)
    graph = {m: sorted(_module_imports(p, modules, root)) for m, p in paths.items()}
    # a package's __init__ re-exporting its modules is not a circle with them
    graph = {m: [d for d in deps if not (d and m.startswith(d + ".") and paths[d].name == "__init__.py")]
             for m, deps in graph.items()}
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    import sys as _sys

    _sys.setrecursionlimit(10000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_itself_round_a_circle():
    """0 circles in the house: no two modules import each other, directly or through
    others, lazily or not (runner -> backends -> local -> runner was one)."""
    assert import_cycles() == []


def test_the_circle_check_finds_a_lazy_circle(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "a.py").write_text("from . import b\n")
    (tmp_path / "pkg" / "b.py").write_text("def f():\n    from .a import x\n")
    (tmp_path / "pkg" / "c.py").write_text("from .a import y\n")
    assert import_cycles(tmp_path) == [["pkg.a", "pkg.b"]]


def test_pipeline_runs_down_its_three_floors():
    """pipeline/backends/ imports nothing else of pipeline; the build's modules do not import
    pipeline/jobs/ (jobs is the floor above: the backends' Tasks of a build's work)."""
    modules = {_module_of(p) for p in PKG.rglob("*.py")}
    back = []
    for path in sorted((PKG / "pipeline").rglob("*.py")):
        me = _module_of(path)
        for dep in sorted(_module_imports(path, modules)):
            if not dep.startswith("pipeline") or dep == "pipeline":
                continue
            if me.startswith("pipeline.backends") and not dep.startswith("pipeline.backends"):
                back.append(f"{me} imports {dep}")
            elif not me.startswith(("pipeline.jobs", "pipeline.backends")) and \
                    dep.startswith("pipeline.jobs"):
                back.append(f"{me} imports {dep}")
    assert not back, back


def _units_of(pkg: Path) -> set[str]:
    """A package's modules (stems) and subpackages (name/), its __init__ aside."""
    return ({p.stem for p in pkg.glob("*.py") if p.stem != "__init__"}
            | {f"{p.name}/" for p in pkg.iterdir() if p.is_dir() and (p / "__init__.py").exists()})


def test_every_module_is_named_in_its_packages_docstring():
    import re

    missing = []
    for init in sorted(PKG.rglob("__init__.py")):
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        for unit in sorted(_units_of(init.parent)):
            name = unit.rstrip("/")
            if not re.search(r"(?<![\w.])" + re.escape(name) + r"(\.py|/)", doc):
                missing.append(f"{init.parent.relative_to(ROOT)}: {unit}")
    assert not missing, f"name these in their package's docstring: {missing}"


def test_the_readmes_layout_block_names_every_package_and_module():
    """README "## Layout": a package's line (and its more indented continuation lines) lists
    its modules up to a gap of three spaces, then what it is; the top-level modules are
    named as NAME.py. Checked as docs/SCHEMA.md is: the words follow the code."""
    import re

    text = (ROOT / "README.md").read_text()
    block = text.split("## Layout\n\n```\n", 1)[1].split("```", 1)[0].splitlines()
    listed: dict[str, set[str]] = {}
    top: set[str] = set()
    current = None
    for line in block:
        m = re.match(r"  (\w+)/\s+", line)
        rest = line[m.end():] if m else line.strip()
        parts = re.split(r" {3,}", rest.strip()) if rest.strip() else [""]
        names = set(parts[0].split()) - {"(no", "modules)"}
        if m and (PKG / m.group(1)).is_dir():  # a package: its modules, then what it is
            current = m.group(1) if len(parts) == 1 else None  # (its list goes on below)
            listed[m.group(1)] = names
            last = m.group(1)
        elif line.startswith("              ") and current:
            listed[last] |= names
            current = current if len(parts) == 1 else None
        elif not line.startswith("              "):
            current = None
            top |= {n for n in names if n.endswith(".py")}
    packages = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert set(listed) == packages, (set(listed) ^ packages)
    for pkg in packages:
        want = {u.rstrip("/") if not u.endswith("/") else u for u in _units_of(PKG / pkg)}
        got = listed[pkg]
        assert got == want, f"README layout, {pkg}/: {sorted(got ^ want)}"
    modules = {p.name for p in PKG.glob("*.py") if p.name != "__init__.py"}
    assert top == modules, sorted(top ^ modules)


# a file of another project that a docstring cites (its path there)
CITED_ELSEWHERE = {"docs/bop_datasets_format.md"}  # thodan/bop_toolkit's


def test_every_file_a_docstring_comment_or_readme_cites_exists():
    """Words that cite a file of this repository name one that is there (a benchmark, a
    result, a doc, a test): the code's docstrings and comments, the benchmarks, the tests,
    the README and docs/. Not checked: a path of placeholders (NAME, DATE, X) and a path a
    command line writes (after --json, --plot, --out)."""
    import re

    cited = re.compile(r"(?<![\w/.-])((?:benchmarks|docs|tests|scenegen|examples|materials|"
                       r"manifests)/[\w./-]*\w\.(?:py|json|jsonl|sh|png|jpg|md|toml|txt))\b")
    written = re.compile(r"--(?:json|plot|out|examples)[ =]$")
    files = [*PKG.rglob("*.py"), *(ROOT / "benchmarks").rglob("*.py"),
             *(ROOT / "benchmarks").rglob("*.sh"), *(ROOT / "examples").glob("*.py"),
             *(ROOT / "tests").glob("*.py"), ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    missing = []
    for f in files:
        for i, line in enumerate(f.read_text().splitlines(), 1):
            for m in cited.finditer(line):
                rel = m.group(1)
                if rel in CITED_ELSEWHERE or re.search(r"\b(NAME|DATE|X)\b", rel) \
                        or written.search(line[:m.start()]):
                    continue
                if not (ROOT / rel).exists():
                    missing.append(f"{f.relative_to(ROOT)}:{i}: {rel}")
    assert not missing, "cited but not in the repository:\n" + "\n".join(missing)


BENCHMARK_FOLDERS = {"render", "catalog", "reader", "learn", "export"}


def test_benchmarks_live_in_folders_by_what_they_measure_each_naming_its_last_result():
    """benchmarks/: one folder per thing measured (BENCHMARK_FOLDERS), only the shared
    `_common.py` beside them; each script's docstring says what it measures and its last
    result file ("Last result: benchmarks/results/...", checked to exist by the test above,
    or "none committed")."""
    import ast

    bench = ROOT / "benchmarks"
    assert {p.name for p in bench.glob("*.py")} == {"_common.py"}
    assert {p.name for p in bench.iterdir() if p.is_dir() and p.name != "__pycache__"} \
        == BENCHMARK_FOLDERS | {"results"}
    scripts = [p for f in BENCHMARK_FOLDERS for p in (bench / f).glob("*.py")]
    assert len(scripts) > 30
    for p in scripts:
        doc = ast.get_docstring(ast.parse(p.read_text())) or ""
        assert doc.split("\n", 1)[0].strip(), f"{p}: no docstring saying what it measures"
        last = doc.split("Last result:", 1)
        assert len(last) == 2, f"{p}: its docstring names no last result"
        assert "benchmarks/results/" in last[1] or "none committed" in last[1], p


def test_no_function_of_the_package_is_over_60_lines():
    """One function, one screen: none of scenegen/ over 60 lines (issue 64)."""
    import ast

    long = []
    for p in PKG.rglob("*.py"):
        for n in ast.walk(ast.parse(p.read_text())):
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) \
                    and n.end_lineno - n.lineno + 1 > 60:
                long.append(f"{p.relative_to(ROOT)}:{n.lineno} {n.name} "
                            f"({n.end_lineno - n.lineno + 1} lines)")
    assert not long, "\n".join(long)


# The functions of scenegen/ allowed over 40 lines, each with its reason (issue 64: "a
# handful"). Each is over 40 only by its docstring: its code is under 40 lines.
OVER_40 = {
    "learn/network.py train": "the training loop; its docstring is the stopping rule's and "
                              "the batch's contract (15 lines)",
    "workers.py run_isolated": "the supervision loop; its docstring names every argument's "
                               "effect on crashes, retries and lanes",
    "scene/settle.py settle_scene": "the restart loop of the paper's physics rule, one "
                                    "attempt a pass; the docstring says the test hook",
    "learn/runs.py run": "build, train, score as one resumable run; the docstring says "
                         "what is read back",
    "crops/rows.py scene_rows": "the per-frame, per-object crop loop; the docstring says "
                                "both crop modes",
}


def test_functions_over_40_lines_are_a_handful_each_with_its_reason():
    """At most the few of OVER_40 over 40 lines, and each of those only by its docstring
    (issue 64): a new long function is split, or named here with why."""
    import ast

    over = {}
    for p in PKG.rglob("*.py"):
        for n in ast.walk(ast.parse(p.read_text())):
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) \
                    and n.end_lineno - n.lineno + 1 > 40:
                doc = n.body[0] if (n.body and isinstance(n.body[0], ast.Expr)
                                    and isinstance(n.body[0].value, ast.Constant)) else None
                code = n.end_lineno - n.lineno + 1 - (
                    doc.end_lineno - doc.lineno + 1 if doc is not None else 0)
                over[f"{p.relative_to(PKG).as_posix()} {n.name}"] = code
    assert set(over) <= set(OVER_40), sorted(set(over) - set(OVER_40))
    assert len(OVER_40) <= 6
    assert all(code <= 40 for code in over.values()), over
