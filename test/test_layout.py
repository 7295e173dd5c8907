"""The repository's shape: imports point down the layers, no module cycles, the README is a
user's document whose parameter tables match the nodes, and the tracked text stays in the repo."""

import ast
import subprocess
from pathlib import Path

import pytest

from rlslm_ros.ros.node_params import update_readme_tables

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "rlslm_ros"

# What each part of the package may import (besides itself), lowest layer first. core is the
# bottom: it imports nothing of the package above it. testing is for test/ and perf/ only.
ALLOWED = {
    "__init__": set(),
    "core": set(),
    "envs": {"core"},
    "planning": {"core"},
    "node_logic": {"core"},
    "ros": set(),
    "viz": {"core"},
    "training": {"core", "planning", "viz"},
    "methods": {"core", "planning", "training"},
    "evaluation": {"core", "planning", "training", "methods", "viz"},
    "bag": {"core", "node_logic"},
    "nodes": {"core", "node_logic", "ros"},
    "demo": {"core", "bag", "ros", "viz"},
    "testing": {"core", "node_logic", "ros"},
    "cli": {"core", "planning", "training", "methods", "evaluation", "bag", "viz", "demo", "node_logic", "ros"},
}
MAX_README_LINES = 300
MAX_TRACKED_BYTES = 2 * 1024 * 1024


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(path: Path) -> set[str]:
    """Every rlslm_ros module imported anywhere in the file (functions included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("rlslm_ros")}
        elif (isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rlslm_ros")
              and node.level == 0):
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return found


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: {m for m in _imports(path) if m in modules and m != name} for name, path in modules.items()}


def test_imports_only_point_down_the_layers():
    bad = []
    for module, targets in _graph().items():
        part = _part(module)
        assert part in ALLOWED, f"{module}: the layer {part!r} is not in the layer map of this test"
        for target in targets:
            other = _part(target)
            # rlslm_ros/__init__.py holds only __version__: anyone may read it
            if other not in (part, "__init__") and other not in ALLOWED[part]:
                bad.append(f"{module} imports {target}")
    assert not bad, "imports against the layers:\n" + "\n".join(sorted(bad))


def test_no_module_imports_itself_back():
    graph = _graph()
    # Ignore package __init__ edges (importing a submodule runs its package first, not a cycle).
    graph = {m: {t for t in ts if not PACKAGE.joinpath(*t.split(".")[1:], "__init__.py").exists()}
             for m, ts in graph.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in graph.get(node, ()):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_readme_is_short_and_its_parameter_tables_match_the_nodes():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_README_LINES
    assert update_readme_tables(text) == text, "run: python -m rlslm_ros.ros.node_params README.md"


def _tracked() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [line for line in out.splitlines() if (ROOT / line).is_file()]


def test_tracked_text_names_no_issue_number_and_nothing_outside_the_repo():
    import re

    # a day word dates a text; an absolute path names one machine's tree
    pattern = re.compile("|".join([r"\bissue" + r" [0-9]+", "last" + " session", "this" + " session",
                                   r"\.\." + "/shared", r"\bto" + r"day\b", "/wo" + "rk/"]),
                         re.IGNORECASE)
    hits = []
    for name in _tracked():
        if name == "CHANGELOG.md" or not name.endswith((".py", ".md", ".yaml", ".yml", ".toml", ".txt", ".xml",
                                                        ".json")):
            continue
        for i, line in enumerate((ROOT / name).read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{name}:{i}: {line.strip()[:100]}")
    assert not hits, "\n".join(hits)


def test_no_large_files_outside_the_models():
    big = [name for name in _tracked()
           if not name.startswith("models/") and (ROOT / name).stat().st_size > MAX_TRACKED_BYTES]
    assert not big, f"tracked files over 2 MB: {big}"


def test_the_readme_python_example_runs(monkeypatch):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["episode"].reason == "goal"
    assert namespace["field"].shape == (300, 300)
    assert float(namespace["f"]) == pytest.approx(0.1848, abs=1e-4)


def test_gymnasium_make_works_without_arguments():
    import gymnasium

    import rlslm_ros.envs  # noqa: F401  (registers the environment)

    env = gymnasium.make("rlslm/SocialNav-v0")
    obs, info = env.reset(seed=0)
    assert env.unwrapped.scenario.name == "diagonal_cross" and obs.shape == env.observation_space.shape
    env.close()
