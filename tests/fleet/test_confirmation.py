"""The confirmation split: extensions chosen on one half of the test vehicles, confirmed on the other."""

from __future__ import annotations

import pandas as pd
from test_fleet import _synthetic

from benchkit.fleet import confirmation as fc
from benchkit.fleet.analysis import Specification, analyse


def test_the_split_is_by_vehicle_id_alone():
    # reference values: the first byte of sha256("benchkit-confirmation:" + id) by coreutils'
    # `printf 'benchkit-confirmation:EMA02C' | sha256sum`: 8e (even), b8 (even), 51 (odd)
    assert [fc.half_of(v) for v in ("EMA02C", "EN4A1C", "ELPA2C")] == ["A", "A", "B"]
    assert fc.half_of(" EMA02C ") == fc.half_of("EMA02C")  # blanks around an id do not move it
    t = _synthetic(30, 0.1, seed=1, per_vehicle=3)
    h = fc.halves(t)
    assert set(h) == {"A", "B"}
    assert (pd.Series(h).groupby(t["test_vehicle_id"].to_numpy()).nunique() == 1).all()  # a vehicle's rows stay together
    shuffled = t.sample(frac=1.0, random_state=3)
    by_id = dict(zip(t["test_vehicle_id"], h))
    assert [by_id[v] for v in shuffled["test_vehicle_id"]] == list(fc.halves(shuffled))
    assert list(fc.halves(t.iloc[[5]])) == [h[5]]  # nor on the other rows


def _effect_in_half_a_only(n: int = 48, seed: int = 21) -> pd.DataFrame:
    """Cars with a 15 % cold-start excess everywhere and a 4 %-per-unit N/V effect on the hot
    fuel in half A only (the same cars and noise: one seed; B's measurements without the effect)."""
    with_nv, without = _synthetic(n, 0.15, seed, nv_effect=0.04), _synthetic(n, 0.15, seed)
    in_a = fc.halves(with_nv) == "A"
    return pd.concat([with_nv[in_a], without[~in_a]]).sort_values("row").reset_index(drop=True)


def test_an_extension_that_helps_only_on_half_a_is_refused_on_half_b(monkeypatch):
    t = _effect_in_half_a_only()
    h = fc.halves(t)
    a, b = t[h == "A"].reset_index(drop=True), t[h == "B"].reset_index(drop=True)
    seen = []
    original = fc._diagnosis

    def spy(tt, *args):
        seen.append(frozenset(tt["test_vehicle_id"]))
        return original(tt, *args)

    monkeypatch.setattr(fc, "_diagnosis", spy)
    r = fc.choose_and_confirm(a, b, Specification())
    # chosen on A's cars alone, confirmed on B's alone
    assert seen == [frozenset(a["test_vehicle_id"]), frozenset(b["test_vehicle_id"])]
    assert r["chosen"] == ["cold_start", "n_v_ratio"]
    assert r["confirmed"] == ["cold_start"] and "not significant again" in r["refused"]["n_v_ratio"]
    monkeypatch.undo()
    full = analyse(t, k_folds=5)
    conf = full.summary["confirmation"]
    assert conf["a_to_b"]["chosen"] == ["cold_start", "n_v_ratio"]
    assert full.extensions == ("cold_start",) and full.summary["model"]["slopes"] == {}
    assert "n_v_ratio" not in conf["b_to_a"]["chosen"]  # the reverse: B has no N/V effect to choose


def test_a_real_effect_is_confirmed_and_the_split_decides_only_with_confirm():
    """The same N/V effect on every car is chosen on A and confirmed on B; without the
    confirmation the half-A-only effect of the test above goes into the model."""
    t = _synthetic(48, 0.15, seed=21, nv_effect=0.04)
    h = fc.halves(t)
    r = fc.choose_and_confirm(t[h == "A"].reset_index(drop=True), t[h == "B"].reset_index(drop=True), Specification())
    assert r["confirmed"] == ["cold_start", "n_v_ratio"] and r["refused"] == {}
    nv = r["figures"]["n_v_ratio"]
    assert all(v["with"]["median"] < v["without"]["median"] for v in nv.values())
    unconfirmed = analyse(_effect_in_half_a_only(), k_folds=5, spec=Specification(confirm=False))
    assert "n_v_ratio" in unconfirmed.extensions and "confirmation" not in unconfirmed.summary


def test_a_half_too_small_confirms_nothing():
    t = _synthetic(4, 0.15, seed=2)
    r = fc.choose_and_confirm(t.iloc[:2], t.iloc[2:], Specification())
    assert r["confirmed"] == [] and "fewer than" in r["note"]


def test_the_improvement_rule_and_its_use(monkeypatch):
    def figs(with_ext, without):
        return {"bag1": {"with": dict(zip(("median", "p90"), with_ext)), "without": dict(zip(("median", "p90"), without))}}

    assert fc._improves(figs((4.0, 9.0), (5.0, 9.0)))  # median better, 90th percentile equal
    assert not fc._improves(figs((4.0, 9.5), (5.0, 9.0)))  # the 90th percentile worse: refused
    assert not fc._improves(figs((5.0, 9.0), (5.0, 9.0)))  # no better: refused
    assert not fc._improves(figs((None, None), (5.0, 9.0)))  # nothing to judge it by
    # an extension that is significant again but does not improve B's figures is refused
    monkeypatch.setattr(fc, "_improves", lambda _figures: False)
    t = _synthetic(24, 0.15, seed=22)
    h = fc.halves(t)
    r = fc.choose_and_confirm(t[h == "A"].reset_index(drop=True), t[h == "B"].reset_index(drop=True), Specification())
    assert r["chosen"] == ["cold_start"] and r["confirmed"] == []
    assert r["refused"]["cold_start"] == "does not improve the held-out median / 90th percentile it is meant to"
