"""The docs site's raw-RST check (tools/docs_check.py, run by `make docs`) and the roles rewrite
(tools/griffe_rst.py), on HTML as mkdocstrings renders it."""

from __future__ import annotations

import ast
import importlib.util
import sys
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[1] / "tools"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, TOOLS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _row(type_cell: str, description: str = "") -> str:
    """One parameter row as mkdocstrings-python renders a numpy docstring (build/site/api/*.html)."""
    return (
        '<table><tbody><tr class="doc-section-item">\n<td>\n<code>directory</code>\n</td>\n<td>\n'
        f"<code>{type_cell}</code>\n</td>\n<td>\n<div class=\"doc-md-description\">{description}</div>\n</td>\n"
        "<td><em>required</em></td></tr></tbody></table>"
    )


def test_a_numpydoc_type_passes():
    check = _load("docs_check").check_page
    ok = _row("str or <span title='pathlib.Path'>Path</span>", "<p>The campaign's <code>maps/</code> folder.</p>")
    assert check(ok, "api/maps.md") == []


@pytest.mark.parametrize("page, what", [
    (_row("the campaign&#39;s ``maps/`` folder (see :func:`maps_dir`)"), "Type column"),
    (_row("InputError : no artefact, unknown version"), "Type column"),
    ("<p>A clear :class:<code>InputError</code> lists what exists.</p>", "role"),
    ("<p>the ``latest`` version</p>", "unrendered ``"),
    ("<p>\n.. note::\n   text</p>", "directive"),
    ("<p>see `the paper &lt;https://example.org&gt;`_</p>", "RST link"),
])
def test_raw_rst_is_found(page, what):
    found = _load("docs_check").check_page(page, "api/maps.md")
    assert any(what in f for f in found) and all(f.startswith("api/maps.md") for f in found), found


def test_code_listings_are_not_checked():
    assert _load("docs_check").check_page("<pre><code>x = ``literal``  # :class:</code></pre>", "p.md") == []


def test_roles_become_inline_code():
    roles = _load("griffe_rst").roles_as_code
    assert roles("A :class:`~benchkit.maps.lookup.MapLookup` or :func:`maps_dir`.") == "A `MapLookup` or `maps_dir`."
    assert roles(":data:`benchkit.sim.engines.ENGINE_OPTIONS`") == "`benchkit.sim.engines.ENGINE_OPTIONS`"
    assert roles(":py:meth:`torque_loss_nm`, ``x``") == "`torque_loss_nm`, ``x``"


def test_every_public_module_is_on_an_api_page():
    """docs/api/*.md render every public module (``::: benchkit...``); a new module needs its line."""
    root = Path(__file__).resolve().parents[1]
    src = root / "src"
    modules = set()
    for p in src.rglob("*.py"):
        parts = list(p.relative_to(src).with_suffix("").parts)
        parts = parts[:-1] if parts[-1] == "__init__" else parts
        if not any(x.startswith("_") for x in parts):
            modules.add(".".join(parts))
    pages = "".join(p.read_text() for p in sorted((root / "docs" / "api").glob("*.md")))
    listed = {line.split(":::", 1)[1].strip() for line in pages.splitlines() if line.startswith(":::")}
    assert modules - listed == set(), f"not on an API page: {sorted(modules - listed)}"
    assert listed - modules == set(), f"API pages name modules that do not exist: {sorted(listed - modules)}"


def test_every_public_top_level_name_has_a_docstring():
    """Every public top-level function and class in src/benchkit has a docstring (the API pages
    render them; a name without one shows as a bare signature)."""
    src = Path(__file__).resolve().parents[1] / "src"
    missing = []
    for p in sorted((src / "benchkit").rglob("*.py")):
        rel = p.relative_to(src).as_posix()
        for node in ast.parse(p.read_text(encoding="utf-8")).body:
            kinds = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
            if isinstance(node, kinds) and not node.name.startswith("_") and ast.get_docstring(node) is None:
                missing.append(f"{rel}:{node.lineno} {node.name}")
    assert missing == [], "public names without a docstring:\n" + "\n".join(missing)
