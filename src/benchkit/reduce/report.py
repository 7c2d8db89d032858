"""Human summary of a reduction (stderr)."""

from __future__ import annotations

from benchkit.reduce.campaign import CampaignResult

MAX_LISTED = 20


def _excluded_lines(r: CampaignResult) -> list[str]:
    lines = [f"  excluded {e['file']}: {e['reason']}" for e in r.excluded[:MAX_LISTED]]
    if len(r.excluded) > MAX_LISTED:
        lines.append(f"  ... and {len(r.excluded) - MAX_LISTED} more" + (" (see runs.parquet)" if r.out_dir else ""))
    return lines


def summary_text(r: CampaignResult) -> str:
    """The lines `benchkit reduce` prints for one campaign: the failure and its checks, or the
    counts of runs and points, the exclusions, the flags and where the outputs are."""
    if r.error:
        lines = [f"[{r.campaign}] FAILED: {r.error}"]
        lines += [f"  failed check: {f}" for f in r.failures if f not in r.error]
        return "\n".join(lines + _excluded_lines(r) + [f"  warning: {w}" for w in r.warnings])
    cov = r.coverage
    lines = [
        f"[{r.campaign}] {r.n_points} points ({cov.get('present', 0)} of a {cov.get('grid_points', 0)}-point grid), "
        f"{r.n_used} runs used, {r.n_excluded} excluded; output-equipment loss from {r.output_equipment_source}"
    ]
    if cov.get("missing"):
        lines.append(
            f"  missing grid points: {', '.join(cov['missing'][:10])}" + (" ..." if len(cov["missing"]) > 10 else "")
        )
    lines += _excluded_lines(r)
    if r.flag_counts:
        lines.append("  point flags: " + ", ".join(f"{k} {v}" for k, v in r.flag_counts.items()))
    lines += [f"  warning: {w}" for w in r.warnings]
    if r.out_dir:
        lines.append(f"  wrote {r.out_dir}/points.parquet, runs.parquet, reduction.json")
    return "\n".join(lines)
