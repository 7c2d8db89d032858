"""Run logs as rigs write them: MDF4 (asammdf), TDMS (npTDMS), CSV dialects, channel map and units.

The files are real ones, written by asammdf, npTDMS and pyarrow (through the virtual rig or here).
Each bad input is excluded with a message naming the file and the problem; the rest is reduced.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import SMALL

from benchkit.io.channel_map import LogSource, log_source
from benchkit.io.errors import InputError
from benchkit.io.run_log import read_run_log
from benchkit.io.units import UnitProblem, conversion
from benchkit.virtual.rig import write_campaign
from benchkit.virtual.rig_formats import RIG_CHANNELS

#: the campaign's points from a converted format match the CSV twin's to this relative tolerance:
#: kN·m -> N·m (x 1000) changes a sample by at most an ulp (1e-16 relative), and the loss is the
#: small difference of two large torques, which scales that round-off by up to ~1e3
POINT_RTOL = 1e-10
CVT = "runs/cvt_r1.050_n2000_t160_rep2"
POINT = "r1.050_n2000_t160"


@pytest.fixture(scope="module")
def masters(tmp_path_factory):
    root = tmp_path_factory.mktemp("formats")
    return {fmt: Path(write_campaign(replace(SMALL, file_format=fmt), root / fmt)["path"])
            for fmt in ("csv", "mf4", "tdms", "csv-eu")}


@pytest.fixture
def campaign(masters, tmp_path):
    def copy(fmt):
        dst = tmp_path / "raw" / fmt
        shutil.copytree(masters[fmt], dst)
        return dst
    return copy


def _points(res):
    assert res.error is None, res.error
    return pd.read_parquet(f"{res.out_dir}/points.parquet").set_index("point_id").sort_index()


def _excluded(res, file):
    reasons = [e["reason"] for e in res.excluded if e["file"] == file]
    assert reasons, f"{file} not excluded; excluded: {res.excluded}"
    return reasons[0]


def _rest_reduced(res):
    pts = _points(res)
    assert len(pts) == 8
    assert pts.loc[POINT, "n_repeats"] == 2
    assert (pts.drop(index=POINT)["n_repeats"] == 3).all()


def _meta(folder):
    return json.loads((folder / "campaign.json").read_text())


def _set_meta(folder, **keys):
    meta = _meta(folder)
    meta.update(keys)
    (folder / "campaign.json").write_text(json.dumps(meta))


# --- formats give the CSV twin's points --------------------------------------------------------

@pytest.mark.parametrize("fmt", ["mf4", "tdms", "csv-eu"])
def test_format_reduces_to_the_csv_points(fmt, masters, reduce_one, tmp_path):
    from benchkit.reduce.campaign import ReduceSettings, reduce_campaign

    ref = _points(reduce_campaign(masters["csv"], tmp_path / "a", ReduceSettings(workers=1)))
    got = _points(reduce_campaign(masters[fmt], tmp_path / "b", ReduceSettings(workers=1)))
    num = ref.select_dtypes("number").columns
    np.testing.assert_allclose(got[num].to_numpy(float), ref[num].to_numpy(float), rtol=POINT_RTOL, atol=1e-12)
    assert (got["flags"] == ref["flags"]).all()


def test_rig_files_carry_rig_names_and_units(masters):
    from asammdf import MDF
    from nptdms import TdmsFile

    with MDF(f"{masters['mf4']}/{CVT}.mf4") as m:
        assert m.get("T_in").unit == "kN*m" and m.get("n_in").unit == "1/min"
    t = TdmsFile.read(f"{masters['tdms']}/{CVT}.tdms")
    assert t["Rig"]["T_oil"].properties["unit_string"] == "°C"
    head = (masters["csv-eu"] / f"{CVT}.csv").read_text().splitlines()[:2]
    assert head[0] == "Zeit;n_in;T_in;n_out;T_out;T_oil" and "," in head[1] and "." not in head[1]
    assert _meta(masters["mf4"])["channel_map"]["input_torque_nm"] == {"channel": "T_in"}


def test_mdf_torque_converted_from_kilonewton_metres(masters):
    # the same run in CSV (N·m) and MDF4 (kN·m, read back as N·m): equal to the last digit kept
    src = LogSource(channels=tuple((c, _spec(n)) for c, (n, _, _) in RIG_CHANNELS.items()))
    csv = read_run_log(masters["csv"] / f"{CVT}.csv", "cvt", 20.0)
    mdf = read_run_log(masters["mf4"] / f"{CVT}.mf4", "cvt", 20.0, source=src)
    for c in csv.channels:
        np.testing.assert_allclose(mdf.channels[c], csv.channels[c], rtol=2e-16 * 4)
    assert 100 < float(np.median(mdf.channels["input_torque_nm"])) < 200  # N·m, not kN·m


def _spec(name, unit=None, group=None):
    from benchkit.io.channel_map import ChannelSpec

    return ChannelSpec(channel=name, unit=unit, group=group)


# --- units -------------------------------------------------------------------------------------

@pytest.mark.parametrize("unit, channel, x, expected", [
    ("kN*m", "input_torque_nm", 0.12, 120.0),
    ("Nm", "input_torque_nm", 7.0, 7.0),  # pint alone reads 'Nm' as a number-metre
    ("lbf*ft", "output_torque_nm", 1.0, 1.3558179483314004),  # 1 lbf = 4.4482216152605 N, 1 ft = 0.3048 m
    ("1/min", "input_speed_rpm", 2000.0, 2000.0),  # rig usage: revolutions per minute
    ("U/min", "input_speed_rpm", 2000.0, 2000.0),  # pint alone reads 'U' as an enzyme unit
    ("Hz", "input_speed_rpm", 50.0, 3000.0),  # revolutions per second
    ("rad/s", "input_speed_rpm", 2 * np.pi, 60.0),  # one revolution per second
    ("°F", "oil_temp_c", 176.0, 80.0),  # (176 - 32) x 5/9
    ("K", "oil_temp_c", 353.15, 80.0),
    ("ms", "time_s", 50.0, 0.05),
])
def test_unit_conversion(unit, channel, x, expected):
    scale, offset = conversion(unit, channel)
    # tolerance: pint composes its factors in floating point, a few ulps at most
    assert scale * x + offset == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("unit, words", [("kg", "not a unit of torque"), ("zorkmid", "not a known unit")])
def test_unit_problems(unit, words):
    with pytest.raises(UnitProblem, match=words):
        conversion(unit, "input_torque_nm")


# --- campaign.json keys --------------------------------------------------------------------------

@pytest.mark.parametrize("extra, words", [
    ({"channel_map": {"input_torque": {"channel": "T"}}}, "not a contract channel"),
    ({"channel_map": {"input_torque_nm": {"channel": "T", "unit": "kg"}}}, "not a unit of torque"),
    ({"channel_map": {"input_torque_nm": {"channel": "T", "unit": "zorks"}}}, "not a known unit"),
    ({"channel_map": {"input_torque_nm": {"channel": "T"}, "output_torque_nm": {"channel": "T"}}},
     "mapped to both input_torque_nm and output_torque_nm"),
    ({"channel_map": {"input_torque_nm": {"chanel": "T"}}}, "channel_map.input_torque_nm"),
    ({"csv": {"delimiter": ",", "decimal_mark": ","}}, "both ','"),
    ({"csv": {"delimiter": "|"}}, "key 'csv.delimiter'"),
])
def test_channel_map_errors_name_campaign_json(extra, words, tmp_path):
    with pytest.raises(InputError, match=words) as e:
        log_source(extra, tmp_path / "campaign.json")
    assert "campaign.json" in str(e.value)


def test_bad_channel_map_fails_the_campaign(campaign, reduce_one):
    folder = campaign("mf4")
    meta = _meta(folder)
    meta["channel_map"]["output_torque_nm"] = {"channel": "T_in"}
    (folder / "campaign.json").write_text(json.dumps(meta))
    res = reduce_one(folder)
    assert res.error is not None and "campaign.json" in res.error and "'T_in'" in res.error


# --- CSV dialects --------------------------------------------------------------------------------

def _to_eu(path):
    """A contract CSV rewritten as a rig's semicolon / decimal-comma export (names kept)."""
    path.write_text(path.read_text().replace(",", ";").replace(".", ","))


def test_semicolon_decimal_comma_csv_detected(campaign, reduce_one):
    # the case: the user's file is a European export, campaign.json says nothing
    folder = campaign("csv")
    ref = _points(reduce_one(folder))
    _to_eu(folder / f"{CVT}.csv")
    res = reduce_one(folder)
    assert res.n_excluded == 0
    pd.testing.assert_frame_equal(_points(res), ref)


def test_decimal_mark_contradicting_campaign_json(campaign, reduce_one):
    folder = campaign("csv-eu")
    f = folder / f"{CVT}.csv"
    f.write_text(f.read_text().replace(",", "."))  # this one run exported with decimal points
    res = reduce_one(folder)
    reason = _excluded(res, f"{CVT}.csv")
    assert "decimal mark" in reason and "campaign.json" in reason and "'.'" in reason
    _rest_reduced(res)


def test_delimiter_contradicting_campaign_json(campaign, reduce_one):
    folder = campaign("csv-eu")
    f = folder / f"{CVT}.csv"
    f.write_text(f.read_text().replace(",", ".").replace(";", ","))
    res = reduce_one(folder)
    reason = _excluded(res, f"{CVT}.csv")
    assert "delimiter" in reason and "comma-separated" in reason
    _rest_reduced(res)


def test_csv_eu_missing_unit_is_not_guessed(campaign, reduce_one):
    folder = campaign("csv-eu")
    meta = _meta(folder)
    del meta["channel_map"]["input_torque_nm"]["unit"]
    (folder / "campaign.json").write_text(json.dumps(meta))
    res = reduce_one(folder)
    # every run with an input torque is excluded (cvt and input_equipment); output_equipment runs stay
    assert res.n_used == 9 and res.n_excluded == 8 * 3 + 2 * 3
    assert all("no unit for 'T_in'" in e["reason"] for e in res.excluded)


def test_missing_mapped_channel(campaign, reduce_one):
    folder = campaign("csv-eu")
    f = folder / f"{CVT}.csv"
    f.write_text(f.read_text().replace("T_oil", "Oel"))
    res = reduce_one(folder)
    reason = _excluded(res, f"{CVT}.csv")
    assert "'T_oil'" in reason and "channel_map.oil_temp_c" in reason and "missing" in reason
    _rest_reduced(res)


# --- MDF4 ----------------------------------------------------------------------------------------

def _write_mdf(path, groups):
    """groups: list of (time stamps, [(name, unit, values)])."""
    from asammdf import MDF, Signal

    m = MDF(version="4.10")
    for t, chans in groups:
        m.append([Signal(v, t, name=n, unit=u) for n, u, v in chans], common_timebase=True)
    m.save(path, overwrite=True)
    m.close()


def _channels(path):
    """The rig channels of a CSV run as (name, unit, values) in the rig units, and its time."""
    df = pd.read_csv(path)
    return df["time_s"].to_numpy(), [(n, u, df[c].to_numpy() * k) for c, (n, u, k) in RIG_CHANNELS.items()]


def test_truncated_mdf(campaign, reduce_one):
    folder = campaign("mf4")
    f = folder / f"{CVT}.mf4"
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    res = reduce_one(folder)
    reason = _excluded(res, f"{CVT}.mf4")
    assert "MDF" in reason and ("truncated" in reason or "corrupt" in reason)
    _rest_reduced(res)


def test_corrupt_mdf(campaign, reduce_one):
    folder = campaign("mf4")
    f = folder / f"{CVT}.mf4"
    data = bytearray(f.read_bytes())
    data[64:] = bytes(len(data) - 64)  # the identification block survives, the rest is zeros
    f.write_bytes(bytes(data))
    res = reduce_one(folder)
    reason = _excluded(res, f"{CVT}.mf4")
    assert "MDF" in reason and "corrupt" in reason
    _rest_reduced(res)


def test_mdf_extension_without_signature(campaign, reduce_one):
    folder = campaign("mf4")
    (folder / f"{CVT}.mf4").write_bytes(b"time_s,input_speed_rpm\n0,1\n")
    reason = _excluded(reduce_one(folder), f"{CVT}.mf4")
    assert "MDF4" in reason and "signature" in reason


def test_mdf_channel_at_another_sample_rate(campaign, masters, reduce_one):
    folder = campaign("mf4")
    t, chans = _channels(masters["csv"] / f"{CVT}.csv")
    oil = chans.pop()
    t10 = t[::2]  # oil temperature logged at 10 Hz in its own channel group
    _write_mdf(folder / f"{CVT}.mf4", [(t, chans), (t10, [(oil[0], oil[1], oil[2][::2])])])
    res = reduce_one(folder)
    reason = _excluded(res, f"{CVT}.mf4")
    assert "'T_oil'" in reason and "10 Hz" in reason and "20 Hz" in reason
    _rest_reduced(res)


def test_mdf_groups_with_offset_time_bases_are_resampled(tmp_path):
    # two channel groups at 20 Hz, the second starting 25 ms later: the grid starts at the later
    # start (25 ms), steps 50 ms, and the first group's channels are interpolated linearly
    t = np.arange(200) / 20.0
    t2 = t + 0.025
    speed = 1000.0 + 10.0 * t  # linear: interpolation is exact
    _write_mdf(tmp_path / "r.mf4", [(t, [("n_in", "rpm", speed)]), (t2, [("T_in", "Nm", 50.0 + 0 * t2)])])
    src = LogSource(channels=(("input_speed_rpm", _spec("n_in")), ("input_torque_nm", _spec("T_in"))))
    log = read_run_log(tmp_path / "r.mf4", "input_equipment", 20.0, source=src)
    grid = 0.025 + np.arange(199) / 20.0  # ends at or before the first group's last stamp, 9.95 s
    np.testing.assert_allclose(log.channels["time_s"], grid, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.channels["input_speed_rpm"], 1000.0 + 10.0 * grid, rtol=1e-14)
    assert log.n_samples == 199


def test_mdf_unknown_unit_in_file(campaign, masters, reduce_one):
    folder = campaign("mf4")
    t, chans = _channels(masters["csv"] / f"{CVT}.csv")
    chans[1] = ("T_in", "kilofoo", chans[1][2])
    _write_mdf(folder / f"{CVT}.mf4", [(t, chans)])
    reason = _excluded(reduce_one(folder), f"{CVT}.mf4")
    assert "'T_in'" in reason and "'kilofoo'" in reason and "not a known unit" in reason


def test_mdf_unit_disagrees_with_channel_map(campaign, reduce_one):
    folder = campaign("mf4")
    meta = _meta(folder)
    meta["channel_map"]["input_torque_nm"]["unit"] = "N*m"  # the files say kN*m
    (folder / "campaign.json").write_text(json.dumps(meta))
    res = reduce_one(folder)
    assert res.n_used < 20
    reason = res.excluded[0]["reason"]
    assert "'kN*m'" in reason and "'N*m'" in reason and "T_in" in reason


# --- TDMS ----------------------------------------------------------------------------------------

def test_truncated_tdms(campaign, reduce_one):
    folder = campaign("tdms")
    f = folder / f"{CVT}.tdms"
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * 0.6)])
    res = reduce_one(folder)
    reason = _excluded(res, f"{CVT}.tdms")
    assert "truncated" in reason or "corrupt" in reason
    _rest_reduced(res)


def test_corrupt_tdms(campaign, reduce_one):
    folder = campaign("tdms")
    f = folder / f"{CVT}.tdms"
    data = bytearray(f.read_bytes())
    data[4:40] = b"\xff" * 36  # the lead-in after the signature: table of contents and offsets
    f.write_bytes(bytes(data))
    res = reduce_one(folder)
    reason = _excluded(res, f"{CVT}.tdms")
    assert "TDMS" in reason and "corrupt" in reason
    _rest_reduced(res)


def test_tdms_without_the_mapped_group(campaign, masters, reduce_one):
    from nptdms import ChannelObject, GroupObject, TdmsWriter

    folder = campaign("tdms")
    _, chans = _channels(masters["csv"] / f"{CVT}.csv")
    with TdmsWriter(folder / f"{CVT}.tdms") as w:
        w.write_segment([GroupObject("Measurement")] + [
            ChannelObject("Measurement", n, v, properties={"unit_string": u, "wf_increment": 0.05})
            for n, u, v in chans])
    res = reduce_one(folder)
    reason = _excluded(res, f"{CVT}.tdms")
    assert "group 'Rig'" in reason and "Measurement" in reason
    _rest_reduced(res)


def test_exact_unit_table_agrees_with_pint():
    # the fast table must give what pint gives (same tolerance as above: pint's float composition)
    from benchkit.io.units import EXACT, _pint_conversion

    channel = {"rpm": "input_speed_rpm", "nm": "input_torque_nm", "c": "oil_temp_c", "s": "time_s"}
    for unit, (suffix, scale, offset) in EXACT.items():
        s2, o2 = _pint_conversion(unit, channel[suffix])
        assert s2 == pytest.approx(scale, rel=1e-12) and o2 == pytest.approx(offset, rel=1e-12, abs=1e-12), unit


def test_one_contract_channel_mapped_twice(tmp_path):
    # JSON keeps the last of two equal keys without a word: benchkit refuses the file instead
    path = tmp_path / "campaign.json"
    path.write_text('{"channel_map": {"input_torque_nm": {"channel": "T_in", "unit": "N*m"},'
                    ' "input_torque_nm": {"channel": "T_in2", "unit": "N*m"}}}')
    with pytest.raises(InputError, match="input_torque_nm is given twice"):
        log_source(json.loads(path.read_text()), path)
