"""Provenance: whether a stored result is current, from the code, the inputs and the settings.

Every stage result (a reduction, a map version, a forecast, a diagnosis, a sweep's variants and
outputs) records a :func:`record`: its stage, the digest of the code that computes it, the
content hashes of its inputs, its settings and the ``key`` over all of them. A result is current
when its recorded key equals the key computed now; nothing else (no version number, no
hand-bumped constant) decides.

The code digest of a stage (:func:`code_sha256`) is computed from the source, never from a
hand-kept list: the stage's entry modules (:data:`STAGES`; ``module:function`` for a step that is
one function of a larger module), every benchkit module they import, transitively (imports
anywhere in a module, inside functions too; ``if TYPE_CHECKING:`` blocks are left out; a package
is imported with its modules), the kernel files (``benchkit.jit.KERNEL_FILES``) when the closure
holds the kernel, the bundled data files the closure's modules name, and the versions of Python
and of every third-party distribution the closure imports. Modules enter as their syntax tree, so
comments and formatting do not count; the package's ``__version__`` is left out. See
``docs/provenance.md``.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib
import json
import os
import re
import sys
from pathlib import Path

from benchkit.code_graph import SourceIndex

#: the benchkit package folder the code digests are computed from (tests point it at a copy)
SOURCE_ROOT = Path(__file__).resolve().parent

#: each stage's entry points: a module, or ``module:function`` for a step that is one function of
#: a larger module (its code, the module-level definitions it uses and the modules it uses count)
STAGES: dict[str, tuple[str, ...]] = {
    "reduce": ("benchkit.reduce.campaign",),
    "maps": ("benchkit.maps.stage",),
    "forecast": ("benchkit.pipeline.run:_forecasts",),
    "forecast-cli": ("benchkit.sim.cli:forecast_cmd",),
    "diagnose": ("benchkit.pipeline.run:_diagnoses",),
    "sweep-variant": ("benchkit.sweep.task", "benchkit.sweep.base"),
    "sweep": ("benchkit.sweep.run", "benchkit.sweep.write"),
}


def file_sha256(path: str | Path) -> str:
    """sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def tree_files(folder: str | Path) -> list[str]:
    """The files under ``folder`` as relative POSIX paths, in the order of their path components:
    regular files and links to files; folders behind links are not entered; hidden files and
    folders (names starting with ``.``) are left out."""
    out: list[tuple[str, ...]] = []

    def walk(path: str, parts: tuple[str, ...]) -> None:
        try:
            entries = list(os.scandir(path))
        except OSError:
            return
        for e in entries:
            if e.name.startswith("."):
                continue
            if e.is_dir(follow_symlinks=False):
                walk(e.path, (*parts, e.name))
            elif e.is_file():
                out.append((*parts, e.name))

    walk(str(folder), ())
    return ["/".join(t) for t in sorted(out)]


def raw_tree_sha256(folder: str | Path, known: dict[str, str] | None = None) -> str:
    """sha256 over the sorted relative paths and contents of every file under ``folder``
    (:func:`tree_files`).

    ``known``: the sha256 (hex) of files already read, by relative path (a reduction hashes each
    run file as it reads it): those are not read again, and the digest describes the bytes read.
    """
    folder = Path(folder)
    known = known or {}
    h = hashlib.sha256()
    for rel in tree_files(folder):
        h.update(rel.encode("utf-8") + b"\0")
        if rel in known:
            h.update(bytes.fromhex(known[rel]))
            continue
        try:
            h.update(hashlib.sha256((folder / rel).read_bytes()).digest())
        except OSError:  # the stage that reads it reports it; here it only makes the key differ
            h.update(b"unreadable")
    return h.hexdigest()


def reduction_record(folder: str | Path, settings: dict, known: dict[str, str] | None = None) -> dict:
    """The provenance of a reduction of the campaign ``folder``: its content (every file, see
    :func:`raw_tree_sha256`; ``known``: digests of the files as the reduction read them), the
    reduction settings that enter results and the reducer's code."""
    return record("reduce", {"raw_tree_sha256": raw_tree_sha256(folder, known)}, settings)


def json_sha256(doc) -> str:
    """sha256 of a JSON document in canonical form (sorted keys)."""
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


# -- code digests ------------------------------------------------------------------------------

#: where the parses are kept between processes by default, beside Python's own bytecode cache (not
#: with PYTHONDONTWRITEBYTECODE; a cache: when it cannot be written, each process parses once)
CACHE_FILE = "__pycache__/benchkit-code-index.json"

_INDEX: SourceIndex | None = None
_DIGESTS: dict[str, str] = {}
_CACHE: list = [None, 0]  # the cache file of this index, and how many parses it holds


def refresh(cache_file: str | Path | None = None) -> SourceIndex:
    """Read the source under :data:`SOURCE_ROOT` again (a new run: files may have changed), with
    the parses kept in ``cache_file`` (default :data:`CACHE_FILE` under the package) and in this
    process; new parses are written back to it."""
    global _INDEX
    old = _INDEX
    path = Path(cache_file) if cache_file is not None else None
    if path is None and not sys.dont_write_bytecode:  # (PYTHONDONTWRITEBYTECODE: none beside the package)
        path = SOURCE_ROOT / CACHE_FILE
    _INDEX = SourceIndex(SOURCE_ROOT, SourceIndex.load(path) if path is not None else None)
    if old is not None:  # parses are keyed by content: never stale
        _INDEX.keep(old)
    _CACHE[:] = [path, 0]
    _DIGESTS.clear()
    return _INDEX


def source_index() -> SourceIndex:
    """The index of :data:`SOURCE_ROOT` this process uses (read on first use, see :func:`refresh`)."""
    if _INDEX is None or _INDEX.root != SOURCE_ROOT:
        return refresh()
    return _INDEX


def kernel_files(index: SourceIndex) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``benchkit.jit``'s ``KERNEL_MODULES`` and ``KERNEL_FILES`` (relative to the package), read
    from its source (importing it would put numba into every stage's closure)."""
    sha = index.sha256("benchkit.jit") + index.sha256("benchkit.jit_cache")
    if sha not in _KERNEL:
        _KERNEL[sha] = _kernel_lists(index.tree("benchkit.jit"), index.tree("benchkit.jit_cache"))
    return _KERNEL[sha]


_KERNEL: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {}  # by jit.py's content


def _literal_lists(tree: ast.Module | None, names: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    found: dict[str, tuple[str, ...]] = {}
    for s in tree.body if tree is not None else ():
        if isinstance(s, ast.Assign) and len(s.targets) == 1 and isinstance(s.targets[0], ast.Name):
            name = s.targets[0].id
            if name in names:
                consts = [
                    n.value for n in ast.walk(s.value) if isinstance(n, ast.Constant) and isinstance(n.value, str)
                ]
                found[name] = tuple(c for c in consts if name == "KERNEL_MODULES" or c.endswith(".py"))
    return found


def _kernel_lists(tree: ast.Module, cache_tree: ast.Module | None = None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    found = _literal_lists(tree, ("KERNEL_MODULES", "KERNEL_FILES"))
    if not found.get("KERNEL_FILES"):  # jit.py names the files through benchkit.jit_cache.KERNEL_SOURCES
        found["KERNEL_FILES"] = _literal_lists(cache_tree, ("KERNEL_SOURCES",)).get("KERNEL_SOURCES", ())
    if found.get("KERNEL_MODULES") and found.get("KERNEL_FILES"):
        return found["KERNEL_MODULES"], found["KERNEL_FILES"]
    # not written as literal names: the running module's lists (a stage that holds jit.py imports
    # numba anyway; tests/pipeline/test_provenance_digest.py says when the source reading fails)
    jit = importlib.import_module("benchkit.jit")
    here = Path(str(jit.__file__)).resolve().parent
    return tuple(jit.KERNEL_MODULES), tuple(Path(f).resolve().relative_to(here).as_posix() for f in jit.KERNEL_FILES)


def _kernel_modules(index: SourceIndex, modules: set[str]) -> set[str]:
    """The modules of every file the compiled kernel holds (``benchkit.jit.KERNEL_FILES``), when
    ``modules`` hold the compiled loop (the last of ``benchkit.jit.KERNEL_MODULES``)."""
    if "benchkit.jit" not in modules:
        return set()
    kernel_modules, files = kernel_files(index)
    if kernel_modules[-1] not in modules:
        return set()
    by_rel = {p.relative_to(index.root).as_posix(): m for m, p in index.files.items()}
    return {by_rel[f] for f in files}


@functools.lru_cache(maxsize=1)
def _installed() -> dict[str, str]:
    """Installed distributions' versions by normalised name, from the ``*.dist-info`` folder names
    on ``sys.path`` (no metadata file is parsed: this is read on every run)."""
    out: dict[str, str] = {}
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for n in names:
            if n.endswith(".dist-info") and "-" in n:
                dist, _, version = n[: -len(".dist-info")].partition("-")
                out.setdefault(re.sub(r"[-_.]+", "_", dist).lower(), version)
    return out


def _versions(externals: set[str]) -> dict[str, str]:
    """Installed versions of the third-party packages imported under these top-level names."""
    out = {}
    for top in sorted(externals):
        v = _installed().get(re.sub(r"[-_.]+", "_", top).lower())
        if v is None:  # an import name that is not its distribution's (yaml: PyYAML)
            try:
                v = str(getattr(importlib.import_module(top), "__version__", "unknown"))
            except ImportError:
                v = "not installed"
        out[top] = v
    return out


def _data_files(root: Path, strings: set[str]) -> dict[str, str]:
    """sha256 of every bundled data file under a ``benchkit/data`` entry the modules name."""
    data = root / "data"
    names = {p.name for p in data.iterdir()} if data.is_dir() else set()
    out = {}
    for name in sorted(names & strings):
        top = data / name
        for p in sorted([top] if top.is_file() else (q for q in top.rglob("*") if q.is_file())):
            out[p.relative_to(root).as_posix()] = file_sha256(p)
    return out


def code_parts(stage: str) -> dict:
    """What the code digest of ``stage`` (a key of :data:`STAGES`) is made of: the module digests,
    the entry functions' definitions, the bundled data files, Python and the third-party versions."""
    index = source_index()
    seeds: set[str] = set()
    functions: list[str] = []
    for entry in STAGES[stage]:
        module, _, function = entry.partition(":")
        if function:
            used, digests = index.function(module, function)
            seeds |= used
            functions += digests
        else:
            seeds.add(module)
    modules = index.closure(seeds)
    modules |= index.closure(_kernel_modules(index, modules))
    infos = {m: index.info(m) for m in sorted(modules)}
    named = {s for i in infos.values() if "benchkit.data" in i.strings for s in i.strings}
    return {
        "modules": {m: i.digest for m, i in infos.items()},
        "functions": functions,
        "data": _data_files(index.root, named),
        "python": f"{sys.implementation.name} {sys.version.split()[0]}",
        "packages": _versions({e for i in infos.values() for e in i.externals}),
    }


def code_sha256(stage: str) -> str:
    """The digest of the code that computes ``stage`` (computed once per :func:`refresh`)."""
    index = source_index()  # read again first if SOURCE_ROOT changed (that also forgets the digests)
    if stage not in _DIGESTS:
        _DIGESTS[stage] = json_sha256(code_parts(stage))
        if _CACHE[0] is not None and index.parsed > _CACHE[1]:
            try:
                index.save(_CACHE[0])
                _CACHE[1] = index.parsed
            except OSError:  # a read-only install: parsed again by the next process
                pass
    return _DIGESTS[stage]


def record(stage: str, inputs: dict, settings: dict) -> dict:
    """A result's provenance: its stage, code digest, inputs (content hashes), settings and key."""
    doc = {"stage": stage, "code_sha256": code_sha256(stage), "inputs": inputs, "settings": settings}
    return {**doc, "key": _key(doc)}


def _key(rec: dict) -> str:
    return json_sha256({k: rec.get(k) for k in ("stage", "code_sha256", "inputs", "settings")})


def recorded(path: str | Path) -> dict | None:
    """The provenance a result's JSON file records (its ``provenance`` object), or None when the
    file is missing, unreadable or records none."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    rec = doc.get("provenance") if isinstance(doc, dict) else None
    return rec if isinstance(rec, dict) else None


def is_current(recorded: object, now: dict) -> bool:
    """Whether a stored result's recorded provenance has the key of ``now`` (:func:`record`)."""
    # the recorded parts must give the recorded key too: a record edited by hand is not current
    return isinstance(recorded, dict) and recorded.get("key") == now["key"] == _key(recorded)


def why_stale(recorded: object, now: dict) -> str:
    """Why a stored result is not current, in words: which parts of its provenance changed."""
    if not isinstance(recorded, dict) or "key" not in recorded:
        return "no provenance recorded"
    parts = (("code", "code_sha256"), ("inputs", "inputs"), ("settings", "settings"))
    changed = [name for name, k in parts if json_sha256(recorded.get(k)) != json_sha256(now[k])]
    return (" and ".join(changed) + " changed") if changed else "its key differs"
