"""MDF4 and TDMS runs checked as one array against the Arrow table of the same file.

``run_from_bytes`` puts the channels of a file with its own time bases straight into a float64
array for the run's checks (``contract_matrix`` + ``validate_matrix``); ``read_table`` +
``validate_table`` go through an Arrow table, the path every tabular format takes. The reference
here is the table path: for real files written by asammdf and npTDMS, good and damaged (NaN gaps,
time running back, a short run, a channel at another rate, two offset time bases that are
resampled, kN·m converted), both must give the same channels to the bit and the same error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchkit.io.channel_map import ChannelSpec, LogSource
from benchkit.io.errors import InputError
from benchkit.io.run_log import read_table, run_bytes, run_from_bytes, validate_table

RATE_HZ = 20.0
N = 200  # 10 s at 20 Hz
SOURCE = LogSource(
    channels=(
        ("input_speed_rpm", ChannelSpec(channel="n_in")),
        ("input_torque_nm", ChannelSpec(channel="T_in")),
    )
)


def _channels(n: int = N):
    rng = np.random.default_rng(7)
    t = np.arange(n) / RATE_HZ
    return t, 2000.0 + rng.normal(0, 2, n), 0.05 + rng.normal(0, 3e-4, n)  # r/min, kN·m


def _variants():
    t, n_in, t_in = _channels()
    gap, many, back = n_in.copy(), n_in.copy(), t.copy()
    gap[50:52] = np.nan  # bridged: 2 samples dropped, flagged
    many[20:60] = np.nan  # 20 % NaN: excluded
    back[80] = back[78]  # time runs back at sample 81
    neg = t_in.copy()
    neg[5] = -0.0
    return {
        "good": [(t, n_in, t_in)],
        "negative zero": [(t, n_in, neg)],
        "short NaN gap": [(t, gap, t_in)],
        "too many NaN": [(t, many, t_in)],
        "time runs back": [(back, n_in, t_in)],
        "short run": [(t[:150], n_in[:150], t_in[:150])],
        "one sample": [(t[:1], n_in[:1], t_in[:1])],
        "10 Hz": [(t * 2, n_in, t_in)],
        "offset groups": [(t, n_in, None), (t + 0.025, None, t_in)],
        "groups not overlapping": [(t, n_in, None), (t + 20.0, None, t_in)],
    }


def _write_mdf(path: Path, groups) -> None:
    from asammdf import MDF, Signal

    m = MDF(version="4.10")
    for t, n_in, t_in in groups:
        sigs = [Signal(v, t, name=n, unit=u) for n, u, v in (("n_in", "1/min", n_in), ("T_in", "kN*m", t_in))
                if v is not None]
        m.append(sigs, common_timebase=True)
    m.save(path, overwrite=True)
    m.close()


def _write_tdms(path: Path, groups) -> None:
    from nptdms import ChannelObject, GroupObject, TdmsWriter

    objects = []
    for k, (t, n_in, t_in) in enumerate(groups):
        g = f"G{k}"
        props = {"wf_start_offset": float(t[0]), "wf_increment": float(t[1] - t[0]) if len(t) > 1 else 0.05}
        objects.append(GroupObject(g))
        objects += [ChannelObject(g, n, v, properties={**props, "unit_string": u})
                    for n, u, v in (("n_in", "1/min", n_in), ("T_in", "kN*m", t_in)) if v is not None]
    with TdmsWriter(path) as w:
        w.write_segment(objects)


def _outcome(path: Path, fast: bool):
    """What a reader makes of the file: the channels and flags, or the error's reason and place."""
    try:
        if fast:
            log = run_from_bytes(path, run_bytes(path)[0], SOURCE, "input_equipment", RATE_HZ, 10.0)
        else:
            table = read_table(path, SOURCE, "input_equipment", RATE_HZ)[0]
            log = validate_table(path, table, "input_equipment", RATE_HZ, 10.0)
    except InputError as exc:
        return ("error", exc.reason, exc.row, exc.channel)
    return ("log", {k: v.tobytes() for k, v in log.channels.items()}, log.matrix.tobytes(), log.n_samples,
            log.duration_s, log.flags)


@pytest.mark.parametrize("fmt, write", [("mf4", _write_mdf), ("tdms", _write_tdms)])
@pytest.mark.parametrize("variant", list(_variants()))
def test_array_path_gives_the_table_path(fmt, write, variant, tmp_path):
    if fmt == "tdms" and variant == "time runs back":
        pytest.skip("a TDMS waveform's time stamps are start + k * increment: they cannot run back")
    path = tmp_path / f"run.{fmt}"
    write(path, _variants()[variant])
    fast, table = _outcome(path, True), _outcome(path, False)
    assert fast == table


def test_the_variants_reach_what_they_are_for(tmp_path):
    # the comparison above is only worth its variants: each must end where it is meant to
    expect = {
        "good": "log", "negative zero": "log", "short NaN gap": "nan_gap:2", "too many NaN": "NaN samples",
        "time runs back": "not strictly increasing", "short run": "truncated", "one sample": "only 1 samples",
        "10 Hz": "10 Hz", "offset groups": "log", "groups not overlapping": "do not overlap",
    }
    for variant, groups in _variants().items():
        _write_mdf(tmp_path / "r.mf4", groups)
        got = _outcome(tmp_path / "r.mf4", True)
        text = " ".join(map(str, got[1:2] + got[-1:])) if got[0] == "error" else " ".join(["log", *got[-1]])
        assert expect[variant] in text, (variant, got[:2] if got[0] == "error" else got[-1])


def test_converted_and_resampled_values(tmp_path):
    # kN·m -> N·m (x 1000); the grid starts with the later group, 25 ms in: the first group's speed
    # half-way between two of its samples (linear interpolation: their mean), the torque at its own
    # stamps (to the round-off of the grid's k / rate against the file's t + 0.025)
    t, n_in, t_in = _channels()
    _write_mdf(tmp_path / "r.mf4", [(t, n_in, None), (t + 0.025, None, t_in)])
    log = run_from_bytes(tmp_path / "r.mf4", run_bytes(tmp_path / "r.mf4")[0], SOURCE, "input_equipment", RATE_HZ,
                         10.0)
    grid = 0.025 + np.arange(N - 1) / RATE_HZ
    np.testing.assert_allclose(log.channels["time_s"], grid, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.channels["input_speed_rpm"], (n_in[:-1] + n_in[1:]) / 2, rtol=1e-12)
    np.testing.assert_allclose(log.channels["input_torque_nm"], t_in[:-1] * 1000.0, rtol=1e-12)
    assert log.matrix.dtype == np.float64 and log.matrix.shape == (N - 1, 3)
