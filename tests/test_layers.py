"""The package's layers hold: which folder may import which, no module reads another's
underscore names, and importing the package loads no layer it does not need.

Every import is read from the source (``ast``), those inside functions too, so that a lazy
import cannot cross a layer unseen.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "flapmav_env"

#: What each layer may import besides itself (the package root ``flapmav_env`` is its own
#: row: it registers the environments and names the public API).
ALLOWED: dict[str, set[str]] = {
    "_core": set(),
    "flapmav_env": {"_core", "envs"},
    "envs": {"_core"},
    "serving": {"_core", "envs"},
    "study": {"_core", "envs"},
    "learn": {"_core", "envs", "study"},
    "benchmark": {"_core", "envs", "serving", "study", "learn"},
    "plots": {"_core", "envs", "study", "learn", "benchmark"},
    "replay": {"_core", "envs", "study"},
    "cli": {"_core", "envs", "serving", "study", "learn", "benchmark", "plots", "replay", "flapmav_env"},
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> str:
    parts = module.split(".")
    if module == "flapmav_env.__main__":  # python -m flapmav_env: the command
        return "cli"
    if len(parts) == 1:
        return "flapmav_env"
    return parts[1] if parts[1] in ALLOWED else "flapmav_env"


def _imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """Every import of a module: (line, the absolute module imported from, the names)."""
    module = _module_name(path)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [a.name for a in node.names]
            # "from . import wire": each name may be a module of its own.
            if node.module is None:
                found += [(node.lineno, f"{target}.{n}", []) for n in names]
            else:
                found.append((node.lineno, target, names))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name, []) for a in node.names]
    return found


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_layer_imports_only_the_layers_below_it():
    crossings = []
    for path in MODULES:
        mine = _layer(_module_name(path))
        for line, target, _ in _imports(path):
            if not (target == "flapmav_env" or target.startswith("flapmav_env.")):
                continue
            theirs = "_core" if target == "flapmav_env._core" else _layer(target)
            if theirs != mine and theirs not in ALLOWED[mine]:
                crossings.append(f"{path.relative_to(ROOT)}:{line}: {mine} imports {target} ({theirs})")
    assert not crossings, "imports across the layers:\n" + "\n".join(crossings)


def _private_uses(path: Path) -> list[str]:
    """Underscore names of another flapmav module that ``path`` imports or reads: ``from X
    import _name``, and ``obj._name`` on anything but ``self``/``cls`` (or ``super()``)."""
    uses = []
    tree = ast.parse(path.read_text(), str(path))
    siblings = {p.stem for p in path.parent.glob("*.py")}  # the training scripts import each other by name
    for line, target, names in _imports(path):
        first_party = target.startswith("flapmav_env") or target.split(".")[0] in siblings
        if first_party and target != "flapmav_env._core":
            uses += [
                f"{path.relative_to(ROOT)}:{line}: imports {target}.{n}"
                for n in names
                if n.startswith("_") and not n.startswith("__")
            ]
    own_classes = {node.name for node in ast.walk(tree) if isinstance(node, ast.ClassDef)}
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")):
            continue
        owner = node.value
        if isinstance(owner, ast.Name) and owner.id in {"self", "cls", *own_classes}:
            continue
        if isinstance(owner, ast.Call) and isinstance(owner.func, ast.Name) and owner.func.id == "super":
            continue
        # Another object's attribute: allowed when it is this module's own class (a
        # private attribute of an instance the module made), which ast cannot tell; the
        # rule is kept simple instead: only names this module itself defines pass.
        if node.attr in _defined_here(tree):
            continue
        uses.append(f"{path.relative_to(ROOT)}:{node.lineno}: reads .{node.attr}")
    return uses


def _defined_here(tree: ast.Module) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    for node in ast.walk(tree):  # __slots__ = ("_a", "_b")
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__slots__" for t in node.targets):
            names |= {e.value for e in ast.walk(node.value) if isinstance(e, ast.Constant) and isinstance(e.value, str)}
    return names


#: Underscore names of the libraries flapmav builds on that it must reach: SB3's VecEnv
#: keeps the seeds and options of the next reset in ``_seeds``/``_options`` and documents
#: ``_reset_seeds``/``_reset_options`` for subclasses; Gymnasium's ``np_random`` seed
#: lives in ``_np_random_seed``; ``sys._MEIPASS``-style lookups are not used.
LIBRARY_PROTOCOL = {"_seeds", "_reset_seeds", "_reset_options", "_np_random_seed"}


@pytest.mark.parametrize("root", ["flapmav_env", "training"])
def test_no_module_reads_another_modules_underscore_names(root):
    uses = [u for path in sorted((ROOT / root).rglob("*.py")) for u in _private_uses(path)]
    uses = [u for u in uses if u.rsplit(".", 1)[-1] not in LIBRARY_PROTOCOL]
    assert not uses, "underscore names read across modules:\n" + "\n".join(uses)


def test_the_checks_catch_a_crossing_and_a_private_read(tmp_path):
    # The two scans above must be able to fail: a study importing the server, and a
    # module reading another's private attribute.
    fake = tmp_path / "flapmav_env" / "study"
    fake.mkdir(parents=True)
    (fake / "bad.py").write_text(
        "from ..serving.server import Servicer, _Connection\n\ndef f(env):\n    return env._obs\n"
    )
    global ROOT
    saved, ROOT = ROOT, tmp_path
    try:
        path = fake / "bad.py"
        assert _layer(_module_name(path)) == "study"
        targets = [t for _, t, _ in _imports(path)]
        assert targets == ["flapmav_env.serving.server"]
        assert len(_private_uses(path)) == 2
    finally:
        ROOT = saved


def test_importing_the_package_or_a_study_loads_no_environment_module():
    code = (
        "import sys, flapmav_env, flapmav_env._core, flapmav_env.study.sweep; "
        "print(sorted(m for m in sys.modules if m.startswith(('flapmav_env.envs.', 'flapmav_env.serving', 'PIL', 'torch'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert out.strip() == "['flapmav_env.envs.registry']", out


def test_an_old_module_name_still_imports_with_a_warning_naming_the_new_place():
    code = (
        "import warnings; warnings.simplefilter('error')\n"
        "try:\n    import flapmav_env.sb3\nexcept DeprecationWarning as w:\n    print(w)\n"
        "warnings.simplefilter('ignore')\nimport flapmav_env.sb3 as old, flapmav_env.envs.sb3 as new\nprint(old is new)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    ).stdout.split("\n")
    assert out[0] == "flapmav_env.sb3 is now flapmav_env.envs.sb3; import it from there" and out[1] == "True", out


@pytest.mark.parametrize("root", ["flapmav_env", "training", "tests"])
def test_nothing_in_the_repository_imports_a_moved_module_by_its_old_name(root):
    from flapmav_env import MOVED_MODULES

    old = [
        f"{path.relative_to(ROOT)}:{line}: {target}"
        for path in sorted((ROOT / root).rglob("*.py"))
        for line, target, names in _imports(path)
        if target in MOVED_MODULES or any(f"{target}.{n}" in MOVED_MODULES for n in names)
    ]
    assert not old, "old module names:\n" + "\n".join(old)
