"""Orchestrator of `benchkit reduce`: campaign folder in, points/runs tables and summary out.

Pure functions do the work: reading the runs (:mod:`.reading`, in worker processes), the checks
between runs and points (:mod:`.judge`), the tables and their commit (:mod:`.outputs`). The
one commit rule (:mod:`.gate`) decides whether the outputs are written: a campaign that fails
its gate writes nothing and keeps its previous outputs and latest map (``docs/reduction.md`` §7).
`benchkit reduce` and `benchkit pipeline` both reduce through :func:`reduce_campaign`, so both
apply it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from benchkit.io.campaign_meta import read_campaign_meta
from benchkit.io.errors import InputError
from benchkit.io.formats.text import GUESSED_NOTE
from benchkit.provenance import file_sha256, reduction_record
from benchkit.reduce.gate import MAX_EXCLUDED_PCT, gate_failures, refusal
from benchkit.reduce.judge import Reduction, judge
from benchkit.reduce.outputs import REDUCTION_SET, coverage, flag_counts, raw_hash, runs_table, write_outputs
from benchkit.reduce.reading import Campaign, open_campaign, read_runs, unlisted_warning
from benchkit.reduce.steady import SteadyRule

__all__ = ["REDUCTION_SET", "CampaignResult", "ReduceSettings", "duplicate_ids", "find_campaigns", "reduce_campaign",
           "reduce_tree"]  # fmt: skip


@dataclass(frozen=True)
class ReduceSettings:
    """Settings of a reduction. Those that change what is computed enter the settings hash;
    ``workers``, ``progress`` and the commit rule's ``max_excluded_pct`` and ``replace`` do not."""

    steady: SteadyRule = field(default_factory=SteadyRule)
    outlier_k: float = 6.0  # pooled standard deviations from the point median that flag a repeat
    workers: int = 0  # 0: one per core; 1: in-process
    progress: bool = False  # a progress bar on stderr
    #: largest share of the listed runs that may be excluded before the outputs are refused [%]
    max_excluded_pct: float = MAX_EXCLUDED_PCT
    #: replace the outputs a campaign id has from another raw folder
    replace: bool = False

    def hashed(self) -> dict:
        d = asdict(self)
        for k in ("workers", "progress", "max_excluded_pct", "replace"):
            d.pop(k)
        return d

    def sha256(self) -> str:
        return hashlib.sha256(json.dumps(self.hashed(), sort_keys=True).encode()).hexdigest()


@dataclass
class CampaignResult:
    """What one campaign's reduction did (the stage's result type)."""

    campaign: str
    folder: str
    out_dir: str | None = None
    #: why nothing was written (the gate's failures, or the input that could not be read); None: committed
    error: str | None = None
    n_runs_listed: int = 0
    n_used: int = 0
    n_excluded: int = 0
    excluded_pct: float = 0.0
    n_points: int = 0
    excluded: list[dict] = field(default_factory=list)
    #: campaign-level physics failures (equipment, the campaign's losses), each naming the cause
    failures: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    flag_counts: dict[str, int] = field(default_factory=dict)
    coverage: dict = field(default_factory=dict)
    output_equipment_source: str | None = None
    raw_sha256: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def find_campaigns(root: Path) -> list[Path]:
    """A campaign folder is one with ``runs.csv`` or ``campaign.json``; ``root`` may be one."""
    root = Path(root)
    if (root / "runs.csv").exists() or (root / "campaign.json").exists():
        return [root]
    return sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))


def _summarise(res: CampaignResult, c: Campaign, runs, red: Reduction) -> None:
    excl = runs[runs["status"] == "excluded"]
    res.excluded = excl[["file", "reason"]].to_dict("records")
    res.n_excluded, res.n_used = len(excl), int((runs["status"] == "used").sum())
    res.excluded_pct = round(100.0 * res.n_excluded / max(res.n_runs_listed, 1), 3)
    res.n_points = len(red.points)
    res.coverage = coverage(red.points)
    res.flag_counts = flag_counts(red.points)
    res.failures = red.failures
    res.output_equipment_source = red.out.source
    res.warnings += red.warnings + list(c.index.notes)
    guessed = [f for f, flags in zip(runs["file"].tolist(), runs["flags"].tolist()) if GUESSED_NOTE in flags]
    if guessed:
        res.warnings.append(
            f"{len(guessed)} CSV log(s) are not UTF-8 and were read as Windows-1252 (cp1252), e.g. {guessed[0]}; "
            'say so in campaign.json ("csv": {"encoding": "cp1252"}) to make it a rule'
        )
    res.raw_sha256 = raw_hash(c.folder, runs)


def _header(c: Campaign, settings: ReduceSettings, res: CampaignResult, red: Reduction, prov: dict) -> dict:
    m = c.meta
    return {
        "campaign": c.id,
        "transmission": m.transmission,
        "raw_folder": str(c.folder.resolve()),
        "raw_sha256": res.raw_sha256,
        "settings": settings.hashed(),
        "settings_sha256": settings.sha256(),
        "final_drive_ratio": m.final_drive_ratio,
        "oil_temp_setpoint_c": m.oil_temp_setpoint_c,
        "oil_temp_tolerance_c": m.oil_temp_tolerance_c,
        "output_equipment": red.out.to_dict(),
        "input_equipment": red.inp.to_dict(),
        "provenance": prov,
    }


def reduce_campaign(
    folder: str | Path, out_root: str | Path, settings: ReduceSettings = ReduceSettings(), backend=None
) -> CampaignResult:
    """Reduce one campaign folder; bad input is reported in the result, never raised.

    ``backend`` (a :class:`benchkit.backends.Backend` with more than one worker): the run files
    are read as tasks on it, in chunks; None: on ``settings.workers`` local processes.

    The outputs are committed as one set (:mod:`benchkit.io.fileset`) when the campaign passes its
    gate (:mod:`benchkit.reduce.gate`); otherwise nothing is written and ``error`` says why. A
    failure nobody foresaw is that campaign's error too (it is a bug: the message asks for a
    report), so that one broken campaign never stops the others, in `reduce` or `pipeline`.
    """
    folder = Path(folder)
    try:
        return _reduce_campaign(folder, Path(out_root), settings, backend)
    except Exception as exc:  # noqa: BLE001 - a bug in one campaign must not abort the rest
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        return CampaignResult(
            campaign=folder.name,
            folder=str(folder),
            error=f"{folder}: could not be reduced ({type(exc).__name__}: {first}); nothing written; this is a "
            "benchkit bug: please report it with the folder",
        )


def _reduce_campaign(folder: Path, out_root: Path, settings: ReduceSettings, backend) -> CampaignResult:
    res = CampaignResult(campaign=folder.name, folder=str(folder))
    seen = _digests(folder, ("campaign.json", "runs.csv"))  # before reading: a later change makes it stale
    try:
        c = open_campaign(folder)
        res.campaign = c.id
        res.n_runs_listed = len(c.index.rows) + len(c.index.refused)
        warning = unlisted_warning(folder, set(c.index.rows["file"]))
        res.warnings += [warning] if warning else []
        runs, refused = read_runs(c, settings.steady, settings.workers, settings.progress, backend)
        seen.update(zip(runs["file"].tolist(), runs["sha256"].tolist()))  # each run's bytes as they were read
        red = judge(c, runs, settings.outlier_k)
    except InputError as exc:
        res.error = str(exc)
        return res
    prov = reduction_record(folder, settings.hashed(), {f: d for f, d in seen.items() if d})
    runs = runs_table(red.runs, red.cvt_all, refused, c.id)
    _summarise(res, c, runs, red)
    out_dir = out_root / c.out_name
    failures = gate_failures(res, folder, out_dir, settings.max_excluded_pct, settings.replace)
    if failures:
        res.error = refusal(failures, out_dir)
        return res
    res.error = write_outputs(out_dir, _header(c, settings, res, red, prov), res.to_dict(), red.points, runs)
    res.out_dir = None if res.error else str(out_dir)
    return res


def _digests(folder: Path, names: tuple[str, ...]) -> dict[str, str]:
    """The sha256 of the named files of ``folder`` that can be read, by name."""
    out = {}
    for name in names:
        try:
            out[name] = file_sha256(folder / name)
        except OSError:
            continue
    return out


def duplicate_ids(folders: list[Path]) -> dict[Path, str]:
    """Folders whose campaign id another folder also has: ``{folder: error}`` naming both.

    Two folders with one id would write the same outputs; neither is reduced. A folder whose
    ``campaign.json`` cannot be read is left to :func:`reduce_campaign` to report.
    """
    ids: dict[str, list[Path]] = {}
    for f in folders:
        try:
            ids.setdefault(read_campaign_meta(f).campaign or f.name, []).append(f)
        except InputError:
            continue
    errors = {}
    for cid, fs in ids.items():
        if len(fs) > 1:
            for f in fs:
                others = ", ".join(str(o) for o in fs if o != f)
                errors[f] = (
                    f"{f / 'campaign.json'}: campaign id {cid!r} is also the id of {others}: two folders with "
                    "one id would write the same outputs; give each its own 'campaign' in campaign.json "
                    "(neither was reduced)"
                )
    return errors


def reduce_tree(
    root: str | Path, out_root: str | Path, settings: ReduceSettings = ReduceSettings(), backend=None
) -> list[CampaignResult]:
    """Reduce every campaign folder under ``root`` (or ``root`` itself if it is one), each on its own.

    ``backend``: where (:func:`benchkit.reduce.archive.reduce_folders`); None: here, the runs on
    ``settings.workers`` local processes."""
    from benchkit.reduce.archive import reduce_folders

    root = Path(root)
    if not root.is_dir():
        return [CampaignResult(campaign=root.name, folder=str(root), error=f"{root}: not a folder")]
    folders = find_campaigns(root)
    if not folders:
        return [
            CampaignResult(
                campaign=root.name,
                folder=str(root),
                error=f"{root}: no campaign folder (one with campaign.json and runs.csv) here",
            )
        ]
    dup = duplicate_ids(folders)
    done = iter(reduce_folders([f for f in folders if f not in dup], out_root, settings, backend))
    return [CampaignResult(campaign=f.name, folder=str(f), error=dup[f]) if f in dup else next(done) for f in folders]
