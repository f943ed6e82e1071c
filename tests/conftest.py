import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from robokit import gl

gl.setup()  # the tests are an entry point: headless GL before anything imports mujoco

ROOT = Path(__file__).resolve().parents[1]

#: tests that take over about 2 s on this 2-core machine (``pytest --durations=0``, measured
#: with other jobs running), marked ``slow`` here so test files need no edit; ``make
#: test-quick`` leaves them out, ``make test`` runs them. Tests that use the session's Ray
#: are marked ``ray`` by the fixture; whole files set ``pytestmark`` themselves.
SLOW = {
    "test_architecture.py::test_a_notebook_keeps_its_matplotlib_backend",
    "test_error_corpus_paths.py::test_a_symlink_to_a_run_folder_stays_a_link",
    "test_error_corpus_paths.py::test_a_port_that_is_not_ray_fails_fast_in_one_line",
    "test_error_corpus_paths.py::test_a_closed_pipe_on_an_output_is_quiet",
    "test_robokit_signals.py::test_only_the_project_s_command_processes_hold_signals_at_start",
    "test_architecture.py::test_importing_a_package_changes_nothing",
    "test_cluster.py::test_an_unreachable_cluster_is_one_line_not_a_hang",
    "test_cluster.py::test_results_come_back_in_item_order",
    "test_cluster.py::test_session_reuses_a_running_one",
    "test_effectors.py::test_cli_end_effector",
    "test_error_corpus.py::test_disk_full_and_read_only_through_the_code_path",
    "test_gridworld_cli.py::test_bad_arguments",
    "test_gridworld_cli.py::test_big_maps_are_summarized_and_written",
    "test_gridworld_cli.py::test_user_map_and_run_folders",
    "test_gridworld_plots.py::test_figures_are_bounded",
    "test_gridworld_plots.py::test_run_figures_of_a_small_map",
    "test_gridworld_solvers.py::test_memory_is_checked_before_allocating",
    "test_gym.py::test_check_env_passes_without_warnings",
    "test_gym.py::test_cma_example_learns",
    "test_gym.py::test_episode_matches_the_dm_env_episode",
    "test_gym.py::test_module_form_and_cheap_import",
    "test_gym.py::test_render_is_640x480_headless",
    "test_properties.py::test_sampled_loop_analysis_agrees_with_brute_force",
    "test_report.py::test_bad_results_folder_is_one_line_exit_2",
    "test_report.py::test_missing_results_say_so",
    "test_report.py::test_report_answers_every_question_with_this_runs_numbers",
    "test_robokit_cli.py::test_a_signal_after_the_command_finished_is_still_one_line",
    "test_robokit_cli.py::test_a_signal_while_the_modules_load_is_held_then_one_line",
    "test_robokit_cli.py::test_library_simulations_leave_no_mujoco_log",
    "test_robokit_cli.py::test_mujoco_warnings_stay_off_the_terminal_and_the_folder",
    "test_spinbot_cli.py::test_bench_refuses_zero_repeats",
    "test_spinbot_cli.py::test_degenerate_data_strict_json",
    "test_spinbot_cli.py::test_generate_bad_inputs_leave_no_file",
    "test_spinbot_cli.py::test_generate_identify_roundtrip",
    "test_spinbot_cli.py::test_help_has_units",
    "test_spinbot_cli.py::test_identify_bad_inputs",
    "test_spinbot_cli.py::test_identify_course_data_table",
    "test_spinbot_cli.py::test_identify_iv_and_differentiation",
    "test_spinbot_cli.py::test_identify_plot_is_a_run_folder_recording_every_option",
    "test_spinbot_cli.py::test_identify_with_test_file",
    "test_spinbot_cli.py::test_q3_range_reaching_zero_cli",
    "test_spinbot_cli.py::test_sharded_generate_and_identify_cli",
    "test_spinbot_cli.py::test_view_without_display_says_render",
    "test_spinbot_identify.py::test_iv_is_consistent_where_least_squares_is_biased",
    "test_spinbot_identify.py::test_least_squares_warns_when_regressors_come_from_noisy_positions",
    "test_spinbot_identify.py::test_recovers_grey_box_parameters_noise_free",
    "test_spinbot_shards.py::test_shards_made_on_ray_are_byte_identical_to_local_ones",
    "test_suite.py::test_docs_example_runs",
    "test_suite.py::test_physics_render_headless",
    "test_suite.py::test_same_seed_same_episode",
    "test_suite.py::test_task_passes_dm_env_conformance_and_steps_in_spec",
    "test_thrower_bench.py::test_convergence_study_against_rk4",
    "test_thrower_cli.py::test_a_bad_ray_address_is_one_line",
    "test_thrower_cli.py::test_compare_is_the_comparison_of_homework",
    "test_thrower_cli.py::test_homework_small_and_the_best_throw",
    "test_thrower_cli.py::test_module_entry_point",
    "test_thrower_cli.py::test_train_writes_a_complete_run_folder",
    "test_thrower_experiments.py::test_exploration_on_ray_equals_the_local_one",
    "test_thrower_experiments.py::test_homework_writes_only_what_its_parts_make",
    "test_thrower_experiments.py::test_the_homework_sweep_on_ray_equals_the_local_one_bit_for_bit",
    "test_thrower_search.py::test_policy_gradient_with_baseline_improves",
    "test_thrower_search.py::test_reps_and_slow_sigma_improve",
    "test_thrower_task.py::test_landing_point_converges",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = item.nodeid.split("[")[0].removeprefix("tests/")
        if name in SLOW:
            item.add_marker(pytest.mark.slow)
        fixtures = getattr(item, "fixturenames", ())
        if "ray_session" in fixtures:
            item.add_marker(pytest.mark.ray)
        if item.nodeid.startswith("tests/test_report.py") and "results" in fixtures:
            item.add_marker(pytest.mark.slow)  # its module fixture runs every command (60 s)


def run_cli(module: str, *args: str, cwd=None, check=False) -> subprocess.CompletedProcess:
    """Run ``python -m module args`` and capture its output."""
    env = dict(os.environ)  # the CLIs choose their GL backend themselves
    proc = subprocess.run(
        [sys.executable, "-m", module, *args], cwd=cwd, capture_output=True, text=True, env=env,
        timeout=600,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"{module} {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc


def run_in_process(module: str, *args, check=False) -> subprocess.CompletedProcess:
    """``module``'s command run by its ``main`` in this process (as :func:`run_cli` runs it in
    a new one, about 1 s of start-up saved per call): the same CompletedProcess fields."""
    import contextlib
    import importlib
    import io

    main = importlib.import_module(f"{module}.cli").main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main([str(a) for a in args])
        except SystemExit as exc:  # argparse
            rc = exc.code
    proc = subprocess.CompletedProcess([module, *map(str, args)], rc, out.getvalue(), err.getvalue())
    if check and rc != 0:
        raise AssertionError(f"{module} {' '.join(map(str, args))} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc


@pytest.fixture
def course_data() -> Path:
    from spinbot.data import course_data_path

    return course_data_path()


@pytest.fixture(scope="session")
def ray_session():
    """One local Ray (2 CPUs) for the whole test session, shared by every test file."""
    from robokit import cluster

    with cluster.session(num_cpus=2) as s:
        yield s


@pytest.fixture
def in_process(capsys):
    """``in_process(module, *args)``: run a command's ``main`` in this process; returns
    (status, stdout, stderr)."""
    import importlib

    def run(module: str, *args):
        main = importlib.import_module(f"{module}.cli").main
        try:
            rc = main([str(a) for a in args])
        except SystemExit as exc:  # argparse
            rc = exc.code
        out = capsys.readouterr()
        return rc, out.out, out.err
    return run


@pytest.fixture
def loaded_after():
    """``loaded_after(code, names)``: which of the top-level modules ``names`` a fresh
    interpreter has loaded after running ``code`` (sorted), for "X is never imported" tests."""
    def loaded(code: str, names) -> list[str]:
        probe = (f"{code}\nimport sys\n"
                 f"print(sorted({{m.split('.')[0] for m in sys.modules}} & {set(names)!r}))")
        out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                             check=True, timeout=300)
        return ast.literal_eval(out.stdout.strip().splitlines()[-1])
    return loaded
