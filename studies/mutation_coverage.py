"""Lines of the mutated modules that no test of the mutation selection executes (issue 15).

A mutant on such a line survives whatever it changes: it is a missing test found without running
a single mutant.  coverage.py runs the test selection of ``[tool.mutmut]`` once over the modules
mutmut mutates; each mutant is placed on its source line by comparing its function with the
original one in mutmut's generated ``mutants/`` copy (``x_f__mutmut_orig`` against
``x_f__mutmut_N``, ``xǁClassǁmethod__…`` for methods), so the whole population of mutants on
never-executed lines is counted, not only a sample's.

Used by ``python -m studies.mutation_testing --coverage``.
"""

from __future__ import annotations

import ast
import difflib
import json
import subprocess
import sys
import tomllib
from pathlib import Path

MARK = "__mutmut_"


def module_of(name: str) -> str:
    """A mutant's source file: ``workbench.riccati.x_f__mutmut_3`` -> ``workbench/riccati.py``."""
    return name.rsplit(".", 1)[0].replace(".", "/") + ".py"


def _definitions(source: str) -> dict[str, int]:
    """mutmut's name of every top-level function and method of `source` -> its ``def`` line."""
    out = {}
    for node in ast.parse(source).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[f"x_{node.name}"] = node.lineno
        elif isinstance(node, ast.ClassDef):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    out[f"xǁ{node.name}ǁ{sub.name}"] = sub.lineno
    return out


def _generated_functions(source: str) -> dict[str, list[str]]:
    """Every ``…__mutmut_…`` function of a generated file -> its lines after the ``def`` line."""
    lines = source.splitlines()
    return {node.name: lines[node.lineno:node.end_lineno]
            for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and MARK in node.name}


def mutant_lines(mutants: Path, root: Path, modules: list[str]) -> dict[str, int | None]:
    """``{mutant name: line of the original source it changes}`` (None where it cannot be
    placed: a function this does not find in the source under mutmut's name for it).

    The generated ``x_f__mutmut_orig`` is the original body; the first line a mutant's body
    differs on, counted from the ``def`` line of ``f`` in the source, is the changed line (the
    ``def`` line itself when the bodies are the same: a default argument changed).
    """
    out: dict[str, int | None] = {}
    for module in modules:
        generated = mutants / module
        if not generated.exists():
            continue
        package = module[: -len(".py")].replace("/", ".")
        defs = _definitions((root / module).read_text(encoding="utf-8"))
        funcs = _generated_functions(generated.read_text(encoding="utf-8"))
        for name, body in funcs.items():
            base, _, tag = name.rpartition(MARK)
            if tag == "orig":
                continue
            orig = funcs.get(base + MARK + "orig")
            if orig is None or base not in defs:
                out[f"{package}.{name}"] = None
                continue
            ops = difflib.SequenceMatcher(a=orig, b=body, autojunk=False).get_opcodes()
            first = next((i1 for op, i1, *_ in ops if op != "equal"), None)
            # the body the same: the change is on the def line (a default argument)
            out[f"{package}.{name}"] = defs[base] if first is None else defs[base] + 1 + first
    return out


def run_coverage(root: Path, out_json: Path, env: dict) -> float:
    """coverage.py (branch mode) over ``[tool.mutmut]``'s test selection, restricted to the
    mutated modules; the JSON report is written to `out_json`.  Returns the wall time (s)."""
    import time

    config = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["mutmut"]
    data = out_json.with_suffix(".coverage")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "coverage", "run", "--branch", f"--data-file={data}",
                    "--include=" + ",".join(config["only_mutate"]), "-m", "pytest", "-q",
                    "-p", "no:cacheprovider", "-p", "no:xdist", "-p", "no:randomly",
                    *config["pytest_add_cli_args_test_selection"]],
                   cwd=root, env=env, check=True, capture_output=True)
    subprocess.run([sys.executable, "-m", "coverage", "json", f"--data-file={data}", "-q",
                    "-o", str(out_json)], cwd=root, env=env, check=True, capture_output=True)
    data.unlink(missing_ok=True)
    return time.perf_counter() - t0


def never_executed(coverage_json: Path, modules: list[str]) -> dict[str, list[int]]:
    """``{module: [line, ...]}``: the statements of each mutated module no test executed."""
    files = json.loads(coverage_json.read_text())["files"]
    return {m: sorted(files[m]["missing_lines"]) if m in files else [] for m in modules}


def summarize_gaps(missed: dict[str, list[int]], lines: dict[str, int | None],
                   sample: list[str] | None = None) -> dict:
    """Counts for the report: statements missed, mutants on them (the whole population), and
    the sampled mutants among those."""
    def on_missed(name: str) -> bool:
        return lines.get(name) in set(missed.get(module_of(name), ()))

    hit = sorted(n for n in lines if on_missed(n))
    by_module: dict[str, dict] = {}
    for module, missing in missed.items():
        n_mut = sum(1 for n in hit if module_of(n) == module)
        if missing:
            by_module[module] = {"lines": missing, "mutants": n_mut}
    return {"statements_missed": sum(len(v) for v in missed.values()),
            "mutants": len(lines), "unplaced": sum(1 for v in lines.values() if v is None),
            "mutants_on_missed_lines": len(hit), "by_module": by_module,
            "sampled_on_missed_lines": sorted(n for n in (sample or []) if on_missed(n))}
