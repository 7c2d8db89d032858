"""Shared fixtures: campaigns written by the virtual rig into temporary folders; the reminder to
mark slow tests."""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from benchkit.reduce.campaign import ReduceSettings, reduce_campaign
from benchkit.virtual.rig import RigConfig, write_campaign

#: a test whose call takes longer than this on the 2-core machine is marked ``slow`` (CONTRIBUTING.md):
#: ``make test`` (the unit and physics tests, 3 minutes at most) leaves it out, ``make test-all`` runs it
SLOW_S = 10.0


def pytest_terminal_summary(terminalreporter):
    """List the tests over :data:`SLOW_S` that are not marked ``slow`` (a note; a busy machine
    slows every test, so it fails nothing)."""
    reports = [r for k in ("passed", "failed") for r in terminalreporter.stats.get(k, [])]
    over = sorted(
        (r for r in reports if r.when == "call" and r.duration > SLOW_S and "slow" not in r.keywords),
        key=lambda r: -r.duration,
    )
    if over:
        terminalreporter.write_sep("-", f"{len(over)} test(s) over {SLOW_S:g} s not marked slow (CONTRIBUTING.md)")
        for r in over:
            terminalreporter.write_line(f"{r.duration:7.1f} s  {r.nodeid}")
    stale = getattr(terminalreporter.config, "_benchkit_stale_slow", [])
    if stale:
        terminalreporter.write_sep("-", f"{len(stale)} SLOW_TESTS entr(y/ies) in tests/conftest.py name no test")
        for k in stale:
            terminalreporter.write_line(f"  {k}")


#: End-to-end tests marked ``slow`` here rather than in their files (one list, so that marking them
#: touches no test module), with the CPU time measured for each (its own process and the children
#: it waited for: on the shared machine the wall time is 2 to 5 times that) and what it runs. An
#: entry is a test id, with or without its parameters, or a whole file. Measured with
#: ``pytest -m "not slow" --durations=60`` and a per-test CPU-time plugin (docs/benchmarks.md,
#: "The test suite"). Tests marked ``@pytest.mark.slow`` in their files are slow as well.
SLOW_TESTS = {
    "tests/fleet/test_epa_heldout.py":
        "131 s CPU (the file, with its imports): the 70 EPA cars forecast and cross-validated, the "
        "calibrated intervals nested in every fold, 3 tests",
    "tests/reduce/test_uncertainty_coverage.py":
        "36.8 s CPU: 30 seeded campaigns reduced (a module fixture), 4 tests",
    "tests/pipeline/test_report.py":
        "15.6 s CPU: the nightly pipeline run for its report (a module fixture), 9 tests",
    "tests/virtual/test_virtual_drum.py":
        "46.2 s CPU: virtual drum folders written and driven, 24 tests",
    "tests/pipeline/test_output_faults.py":
        "5.6 s CPU: commands and the pipeline into full or read-only folders, 6 tests",
    "tests/diagnose/test_oil_fit.py::test_the_fit_returns_the_model_that_wrote_the_logs":
        "5.2 s CPU: a virtual drum folder written for the fit (its fixture)",
    "tests/diagnose/test_diagnose.py::test_replay_of_the_models_own_run_leaves_no_residual":
        "3.0 s CPU: a drum folder diagnosed end to end",
    "tests/diagnose/test_diagnose.py::test_command_writes_the_contract_json":
        "18.7 s CPU: a drum folder diagnosed end to end",
    "tests/diagnose/test_independent_drum.py":
        "46.9 s CPU: a drum folder diagnosed end to end, 5 tests",
    "tests/fleet/test_confirmation.py::test_an_extension_that_helps_only_on_half_a_is_refused_on_half_b":
        "2.6 s CPU: a fleet analysis with its confirmation split",
    "tests/fleet/test_confirmation.py::test_a_real_effect_is_confirmed_and_the_split_decides_only_with_confirm":
        "2.1 s CPU: a fleet analysis with its confirmation split",
    "tests/fleet/test_fleet.py::test_cold_start_is_named_and_the_extension_gains[1]":
        "3.9 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_cold_start_is_named_and_the_extension_gains[2]":
        "2.8 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_an_attribute_effect_is_named_and_extended_nested":
        "3.3 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_folds_never_split_a_test_vehicle":
        "4.4 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_an_attribute_carried_by_two_vehicles_is_not_tested":
        "6.5 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_hybrid_like_cars_are_left_out_with_a_reason":
        "2.2 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_fleet_command_on_real_cars":
        "5.8 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_fleet_gives_the_same_cars_on_every_backend":
        "1.8 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_the_extension_is_chosen_on_each_folds_training_cars_only":
        "1.7 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_a_frozen_model_forecasts_other_cars_without_fitting":
        "3.7 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_too_few_vehicles_or_one_fold_is_a_clear_error_and_missing_bags_are_allowed":
        "1.8 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_alpha_and_estimator_reach_every_fit":
        "2.5 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_a_stricter_alpha_names_less_and_least_squares_is_pulled_by_outliers":
        "10.8 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_the_audit_forecasts_a_held_out_vehicle_as_analyse_does":
        "15.8 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_the_audit_never_shows_a_held_out_vehicle_to_the_choice":
        "4.8 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_the_audit_chooses_by_the_inner_figures":
        "17.2 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_intervals_are_nested_in_the_folds_and_cover_on_synthetic_cars":
        "4.8 s CPU: a fleet forecast and cross-validated analysis",
    "tests/fleet/test_fleet.py::test_a_frozen_model_gives_intervals_from_its_record_alone":
        "3.3 s CPU: a fleet forecast and cross-validated analysis",
    "tests/pipeline/test_pipeline.py::test_second_run_does_nothing_and_says_so":
        "1.8 s CPU: the nightly pipeline end to end",
    "tests/pipeline/test_pipeline.py::test_a_forecast_of_another_engine_or_without_provenance_is_run_again":
        "6.3 s CPU: the nightly pipeline end to end",
    "tests/pipeline/test_pipeline.py::test_changed_raw_file_gives_a_new_map_version_and_keeps_the_old":
        "4.3 s CPU: the nightly pipeline end to end",
    "tests/pipeline/test_pipeline.py::test_a_bad_file_still_gives_results_and_is_listed":
        "2.6 s CPU: the nightly pipeline end to end",
    "tests/pipeline/test_pipeline.py::test_a_failed_campaign_sets_the_exit_status":
        "2.1 s CPU: the nightly pipeline end to end",
    "tests/pipeline/test_pipeline.py::test_killed_runs_leave_readable_artefacts_and_the_next_run_finishes":
        "12.8 s CPU: the nightly pipeline end to end",
    "tests/pipeline/test_pipeline.py::test_drum_folders_are_diagnosed_once":
        "5.1 s CPU: the nightly pipeline end to end",
    "tests/pipeline/test_pipeline.py::test_forecasts_are_the_same_on_every_backend":
        "6.1 s CPU: the nightly pipeline end to end",
    "tests/pipeline/test_pipeline.py::test_sweeps_run_nightly_and_only_what_changed":
        "7.0 s CPU: the nightly pipeline end to end",
    "tests/pipeline/test_workers.py":
        "9.3 s CPU: the nightly pipeline end to end, 2 tests",
    "tests/reduce/test_commit.py::test_a_failing_write_or_rename_at_any_step_leaves_old_or_new":
        "9.1 s CPU: whole campaigns reduced (and the pipeline) under fault injection",
    "tests/reduce/test_commit_rule.py::test_a_gate_failure_in_the_pipeline_keeps_outputs_map_and_forecasts":
        "5.5 s CPU: whole campaigns reduced (and the pipeline) under fault injection",
    "tests/reduce/test_commit_rule.py::test_a_broken_campaign_never_stops_the_nightly_run":
        "2.5 s CPU: whole campaigns reduced (and the pipeline) under fault injection",
    "tests/reduce/test_commit_rule.py::test_an_unforeseen_failure_of_one_campaign_is_its_error_and_the_others_go_on":
        "2.9 s CPU: whole campaigns reduced (and the pipeline) under fault injection",
    "tests/reduce/test_format_twins.py":
        "12.4 s CPU: the bundled campaign written and reduced in each format, 3 tests",
    "tests/reduce/test_reduce_command.py::test_sample_writes_rig_formats":
        "1.9 s CPU: whole campaigns reduced (and the pipeline) under fault injection",
    "tests/sim/test_batch.py::test_threads_give_the_same_numbers_bit_for_bit":
        "21.1 s CPU: batches on numba threads (a threading layer per process)",
    "tests/sim/test_batch.py::test_threaded_batch_picks_a_fork_safe_layer_and_workers_still_fork":
        "1.8 s CPU: batches on numba threads (a threading layer per process)",
    "tests/sim/test_compile_cache.py::test_a_change_to_one_kernel_file_alone_never_loads_a_stale_compiled_entry":
        "3.9 s CPU: the kernel compiled in fresh processes",
    "tests/sweep/test_sweep.py::test_the_same_sweep_gives_identical_rows_on_every_backend":
        "7.2 s CPU: sweeps run end to end on every backend",
    "tests/sweep/test_sweep.py::test_the_command_writes_its_outputs_and_reuses_them":
        "2.1 s CPU: sweeps run end to end on every backend",
    "tests/test_cli.py::test_sample_then_reduce_json":
        "2.6 s CPU: sample and reduce commands end to end",
    "tests/test_notebooks.py":
        "22.1 s CPU: the notebooks executed, 2 tests",
    "tests/virtual/test_drum_isolation.py::test_importing_and_running_the_drum_loads_no_model_module":
        "3.1 s CPU: virtual drum folders written and driven",
}


def _slow_entry(nodeid: str) -> str | None:
    """The :data:`SLOW_TESTS` entry that covers ``nodeid`` (itself, its function or its file)."""
    base = nodeid.split("[", 1)[0]
    for key in (nodeid, base, nodeid.split("::", 1)[0]):
        if key in SLOW_TESTS:
            return key
    return None


@pytest.hookimpl(tryfirst=True)  # before ``-m`` deselects by marker
def pytest_collection_modifyitems(config, items):
    """Mark the tests of :data:`SLOW_TESTS` ``slow``; note the entries that name no collected test
    of a collected file (a test renamed or removed: its entry is stale)."""
    used = set()
    for item in items:
        key = _slow_entry(item.nodeid)
        if key is not None:
            item.add_marker(pytest.mark.slow)
            used.add(key)
    if any("::" in str(a) for a in config.args) or config.option.keyword:
        return  # a selection of tests: an entry of a file may well be outside it
    files = {item.nodeid.split("::", 1)[0] for item in items}
    config._benchkit_stale_slow = sorted(k for k in SLOW_TESTS if k not in used and k.split("::", 1)[0] in files)


#: a small campaign for fault-injection tests: 2 ratios x 2 speeds x 2 torques x 3 repeats
SMALL = replace(RigConfig(), campaign="small", ratios=(1.05, 0.378), input_speeds_rpm=(1000.0, 2000.0),
                input_torques_nm=(60.0, 160.0), input_equipment_speeds_rpm=(1000.0, 2000.0),
                output_equipment_speeds_rpm=(200.0, 600.0, 1000.0), output_equipment_groups=3)


class FaultyOs:
    """Counts os.fsync/replace/rename/mkdir calls (``n``); the ``fail_at``-th raises ``err`` and
    names itself in ``failed_op``. For the fault-injection loops of reduce, maps build and pipeline."""

    def __init__(self, monkeypatch, fail_at=None, err=errno.ENOSPC):
        self.n, self.fail_at, self.err, self.failed_op = 0, fail_at, err, None
        for name in ("fsync", "replace", "rename", "mkdir"):
            monkeypatch.setattr(os, name, self._wrap(name, getattr(os, name)))

    def _wrap(self, name, orig):
        def f(*a, **kw):
            self.n += 1
            if self.n == self.fail_at:
                self.failed_op = name
                raise OSError(self.err, os.strerror(self.err))
            return orig(*a, **kw)

        return f


def tree_digest(folder: Path) -> str:
    """One hash over every file's relative path and bytes below ``folder``."""
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(folder)).encode() + p.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="session")
def rig_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("rig")


@pytest.fixture(scope="session")
def paper_campaign(rig_root) -> Path:
    """The bundled sample campaign (paper truth), written once per test session."""
    cfg = RigConfig.for_truth("paper")
    return Path(write_campaign(cfg, rig_root / cfg.campaign)["path"])


@pytest.fixture(scope="session")
def processed(paper_campaign, tmp_path_factory) -> Path:
    """The sample campaign reduced and mapped once per session, by the commands; the forecast,
    fleet and sweep tests read its map artefact (and write their outputs elsewhere)."""
    from typer.testing import CliRunner

    from benchkit.cli import app

    root = tmp_path_factory.mktemp("sample") / "processed"
    for args in (["reduce", str(paper_campaign), "--out", str(root)], ["maps", "build", str(root)]):
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 0, r.output
    return root


@pytest.fixture(scope="session")
def subaru_campaign(rig_root) -> Path:
    cfg = RigConfig.for_truth("subaru")
    return Path(write_campaign(cfg, rig_root / cfg.campaign)["path"])


@pytest.fixture(scope="session")
def small_master(rig_root) -> Path:
    return Path(write_campaign(SMALL, rig_root / "small-master")["path"])


@pytest.fixture
def small_campaign(small_master, tmp_path) -> Path:
    """A fresh, writable copy of the small campaign for one test to damage."""
    dst = tmp_path / "raw" / "small"
    shutil.copytree(small_master, dst)
    return dst


@pytest.fixture
def reduce_one(tmp_path):
    """Reduce a campaign folder in-process into a temporary output root."""

    def run(folder: Path, **kw):
        return reduce_campaign(folder, tmp_path / "processed", ReduceSettings(workers=1, **kw))

    return run


# --- the simulator's fixtures. Every physics check runs both ways, as pvlib runs ``spa.py``: with
# the kernel compiled by numba, and with the same source as plain Python (``implementation``).

@pytest.fixture(scope="session")
def sim_maps(paper_campaign, tmp_path_factory):
    """The sample campaign's maps, reduced and built once for the simulator tests."""
    import pandas as pd

    from benchkit.maps import build_maps

    res = reduce_campaign(paper_campaign, tmp_path_factory.mktemp("sim"), ReduceSettings(workers=1))
    return build_maps(pd.read_parquet(f"{res.out_dir}/points.parquet"), campaign=res.campaign)


@pytest.fixture(scope="module", params=("compiled", "python"))
def implementation(request) -> str:
    """``compiled`` and ``python``: each test that takes it runs once each way."""
    return request.param
