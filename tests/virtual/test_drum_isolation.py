"""benchkit.virtual shares no code with the model it checks: no import of the simulator, the maps,
the diagnosis or the reducer, at module level or inside a function."""

from __future__ import annotations

import ast
import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import benchkit.virtual

FORBIDDEN = ("benchkit.sim", "benchkit.maps", "benchkit.diagnose", "benchkit.reduce")


def _forbidden(name: str) -> bool:
    return any(name == f or name.startswith(f + ".") for f in FORBIDDEN)


def _imports(path: Path, package: str) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the package
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            names.append(mod)
            names += [f"{mod}.{a.name}" for a in node.names]  # from benchkit import sim
    return names


def test_no_module_of_the_package_imports_the_model():
    pkg_dir = Path(benchkit.virtual.__file__).parent
    modules = [pkg_dir / f"{m.name}.py" for m in pkgutil.iter_modules([str(pkg_dir)])] + [pkg_dir / "__init__.py"]
    assert len(modules) >= 8  # drum, drum_sim, drum_driver, drum_cycles, car, cvt_loss, lookup, truth, rig, ...
    bad = {p.name: [n for n in _imports(p, "benchkit.virtual") if _forbidden(n)] for p in modules}
    assert not {k: v for k, v in bad.items() if v}


def test_the_scan_sees_a_forbidden_import(tmp_path):
    """The scan itself: an import of the simulator, plain, from-, relative or inside a function, is found."""
    src = tmp_path / "m.py"
    src.write_text("def f():\n    from benchkit.sim.loop import simulate\n"
                   "from benchkit import maps\nfrom ..diagnose import run\nimport benchkit.reduce.campaign\n")
    found = [n for n in _imports(src, "benchkit.virtual") if _forbidden(n)]
    assert {"benchkit.sim.loop", "benchkit.maps", "benchkit.diagnose", "benchkit.reduce.campaign"} <= set(found)


def test_importing_and_running_the_drum_loads_no_model_module(tmp_path):
    code = ("import sys, json\n"
            "from benchkit.virtual.drum import DrumConfig, DrumEffects, write_drum_folder\n"
            f"write_drum_folder(DrumConfig(effects=DrumEffects(engine_map=0.05), conditions=(('const60', 'cruise'),)), "
            f"{str(tmp_path / 'd')!r})\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('benchkit'))))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout.strip().splitlines()[-1])
    assert "benchkit.virtual.drum_sim" in loaded  # the check ran where the drum runs
    assert [m for m in loaded if _forbidden(m)] == []
