"""The layout keeps its rules: import layers (import-linter contracts in pyproject.toml),
the lint, and the size of modules and functions."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SOURCES = sorted([*(ROOT / "substrate").rglob("*.py"), *(ROOT / "registration").rglob("*.py")])
#: the limits ARCHITECTURE.md states
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80


def _run(tool: str, *args: str) -> subprocess.CompletedProcess:
    exe = BIN / tool
    if not exe.exists():
        pytest.fail(f"{tool} is not installed beside {sys.executable}: pip install -e '.[test]'")
    return subprocess.run([str(exe), *args], cwd=ROOT, capture_output=True, text=True)


def test_import_contracts_are_kept():
    r = _run("lint-imports")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "0 broken" in r.stdout


def test_ruff_is_clean():
    r = _run("ruff", "check", "--no-cache", ".")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_module_and_function_sizes(path):
    text = path.read_text()
    assert text.count("\n") <= MAX_MODULE_LINES, f"{path.name}: split it by concern"
    long = [f"{n.name} ({n.end_lineno - n.lineno + 1} lines)"
            for n in ast.walk(ast.parse(text))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"{path.name}: {', '.join(long)}"


def test_every_command_is_in_the_command_contract_and_the_command_table():
    """Every ``substrate/cli/<command>.py`` is held by the "Commands import cli.common"
    contract without being listed (an independence contract over ``substrate.cli.*``: a new
    command importing ``cli.build`` or ``cli.main`` fails ``lint-imports``) and is an entry
    of ``COMMANDS``."""
    import pkgutil

    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    cli = ROOT / "substrate" / "cli"
    modules = {m.name for m in pkgutil.iter_modules([str(cli)])} - {"main", "common", "__init__"}
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"][
        "contracts"]
    (contract,) = [c for c in contracts if c["name"].startswith("Commands import cli.common")]
    assert contract["type"] == "independence" and contract["modules"] == ["substrate.cli.*"]
    assert sorted(contract["ignored_imports"]) == ["substrate.cli.* -> substrate.cli.common",
                                                   "substrate.cli.main -> substrate.cli.*"]
    # COMMANDS read from the source (importing cli.main loads every command: seconds)
    (table,) = [n.value for n in ast.parse((cli / "main.py").read_text()).body
                if isinstance(n, ast.Assign)
                and [getattr(t, "id", None) for t in n.targets] == ["COMMANDS"]]
    in_table = {e.id for e in table.elts}
    assert in_table == modules, (
        f"cli/main.py COMMANDS: missing {sorted(modules - in_table)}, "
        f"unknown {sorted(in_table - modules)}")
