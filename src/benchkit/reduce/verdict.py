"""Whether a reduction lost too many runs: the rule behind `benchkit reduce`'s exit status.

A run excluded from a campaign is data the user paid for and must act on (fix the file, the
channel map, the rig). A campaign that loses more than ``max_excluded_pct`` of the runs
``runs.csv`` lists (default :data:`MAX_EXCLUDED_PCT`), or with ``strict`` any run, makes
`benchkit reduce` exit with status 1, and says so.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from benchkit.reduce.campaign import CampaignResult

#: default largest share of a campaign's listed runs that may be excluded [%]
MAX_EXCLUDED_PCT = 5.0


@dataclass(frozen=True)
class Verdict:
    """One campaign's exclusions against the limit."""

    campaign: str
    n_runs_listed: int
    n_excluded: int
    excluded_pct: float
    limit_pct: float
    over_limit: bool
    message: str

    def to_dict(self) -> dict:
        return asdict(self)


def exclusion_verdict(res: CampaignResult, max_excluded_pct: float = MAX_EXCLUDED_PCT, strict: bool = False) -> Verdict:
    """Whether ``res`` lost more than ``max_excluded_pct`` of its runs (``strict``: any) [%]."""
    listed = max(res.n_runs_listed, 1)
    pct = 100.0 * res.n_excluded / listed
    limit = 0.0 if strict else max_excluded_pct
    over = res.n_excluded > 0 and pct > limit
    rule = "--strict allows none" if strict else f"the limit is {limit:g} % (--max-excluded)"
    if over:
        msg = (
            f"[{res.campaign}] lost {res.n_excluded} of {res.n_runs_listed} runs ({pct:.1f} %); {rule}: "
            "fix the files listed above (or their channel map) and reduce again"
        )
    elif res.n_excluded:
        msg = (
            f"[{res.campaign}] {res.n_excluded} of {res.n_runs_listed} runs excluded ({pct:.1f} %; {rule}): "
            "the points listed above lost repeats"
        )
    else:
        msg = ""
    return Verdict(res.campaign, res.n_runs_listed, res.n_excluded, round(pct, 3), limit, over, msg)
