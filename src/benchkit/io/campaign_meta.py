"""``campaign.json`` (data contract section 1), validated with pydantic."""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, field_validator

from benchkit.io.errors import InputError, read_json_object, validated
from benchkit.io.plausible import CAMPAIGN_RANGES, check_json_numbers


class ExpCurveSpec(BaseModel):
    """T = a exp(b n) [N·m], n in r/min (Eq. 37-38)."""

    model_config = ConfigDict(extra="forbid")
    a: float = Field(gt=0)
    b: float


class OutputEquipmentLossSpec(BaseModel):
    """``output_equipment_loss``: the output equipment's loss as two exponential curves (Eq. 37-38).

    Used when the campaign has no ``output_equipment`` runs (data contract section 1); without
    either, the paper's Eq. 37-38 are the default.

    Attributes
    ----------
    curves : list of ExpCurveSpec
        The two bound curves T = a exp(b n) [N·m].
    speed : str
        The speed n the curves are in: ``input`` or ``output`` [r/min].

    References
    ----------
    The paper's Eq. 37-38 (the output equipment's loss; the reducer's use of it is
    ``docs/reduction.md``).
    """

    model_config = ConfigDict(extra="allow")
    curves: list[ExpCurveSpec] = Field(min_length=2, max_length=2)
    speed: Literal["input", "output"] = "input"


class SensorSpec(BaseModel):
    """benchkit extension: a torque sensor's full scale [N·m] and accuracy class [%].

    ``accuracy_of`` says what the class is a percentage of (``docs/reduction.md`` §5):
    ``full_scale`` (the default, how torque-transducer data sheets state it: an error of at most
    class x full scale at any reading) or ``reading`` (a calibrated gain tolerance, the zero tared
    before each run: at most class x the reading)."""

    model_config = ConfigDict(extra="allow")
    full_scale: PositiveFloat
    accuracy_class_pct: float = Field(ge=0)
    accuracy_of: Literal["full_scale", "reading"] = "full_scale"


class CampaignMeta(BaseModel):
    """The keys of ``campaign.json``; extra keys are kept in ``extra``."""

    model_config = ConfigDict(extra="allow")
    campaign: Optional[str] = None
    transmission: Optional[str] = None
    final_drive_ratio: PositiveFloat
    sample_rate_hz: PositiveFloat
    oil_temp_setpoint_c: float
    oil_temp_tolerance_c: PositiveFloat
    output_equipment_loss: Optional[OutputEquipmentLossSpec] = None
    # benchkit extensions (optional)
    run_duration_s: PositiveFloat = 10.0
    sensors: dict[str, SensorSpec] = Field(default_factory=dict)

    @field_validator("campaign")
    @classmethod
    def _nonempty(cls, v):
        if v is not None and not v.strip():
            raise ValueError("must not be empty")
        return v


def read_campaign_meta(folder: str | Path) -> CampaignMeta:
    """Read and validate ``<folder>/campaign.json``.

    Raises
    ------
    InputError
        naming the file and the key at fault, when the file is missing, is not JSON or breaks
        the contract.
    """
    folder = Path(folder)
    path = folder / "campaign.json"
    if not path.is_file():
        raise InputError(
            path,
            "campaign.json is missing: every campaign folder needs one "
            "(keys final_drive_ratio, sample_rate_hz, oil_temp_setpoint_c, "
            "oil_temp_tolerance_c; see the data contract)",
        )
    raw = read_json_object(path)
    check_json_numbers(raw, path, CAMPAIGN_RANGES)  # finite and in range, key named
    meta = validated(CampaignMeta, raw, path)
    if meta.campaign is None:
        meta.campaign = folder.name
    return meta
