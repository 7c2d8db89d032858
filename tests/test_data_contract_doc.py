"""docs/data-contract.md is complete for users and ships in the package."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from benchkit.io.campaign_meta import CampaignMeta
from benchkit.io.channel_map import CONTRACT_CHANNELS, ChannelSpec, CsvDialect
from benchkit.io.formats import FORMATS
from benchkit.io.run_index import INDEX_COLUMNS, KINDS
from benchkit.virtual.rig_formats import RIG_FORMATS

DOC = Path(__file__).resolve().parents[1] / "docs" / "data-contract.md"


def test_packaged_copy_is_the_doc():
    # the wheel carries benchkit/data/data-contract.md (package data); after editing the doc:
    # cp docs/data-contract.md src/benchkit/data/data-contract.md
    assert files("benchkit.data").joinpath("data-contract.md").read_text(encoding="utf-8") == DOC.read_text()


def test_doc_names_every_file_key_column_channel_and_format():
    text = DOC.read_text()
    names = ["campaign.json", "runs.csv", *CampaignMeta.model_fields, *INDEX_COLUMNS, *KINDS, *CONTRACT_CHANNELS,
             "channel_map", *ChannelSpec.model_fields, *CsvDialect.model_fields,
             *(e for f in FORMATS for e in f.extensions), *RIG_FORMATS, "--max-excluded", "--no-maps", "--strict"]
    missing = [n for n in names if f"`{n}`" not in text and f"`{n}:" not in text and f'"{n}"' not in text]
    assert not missing, missing
    for section in ("## 1. Bench campaign", "## 2. Drum test", "## 3. Vehicle"):
        assert section in text
    assert "shared/" not in text
