"""The session command: an experiment file run end to end, from the first process to the report."""

# session_plan says what a session starts and checks before it starts; session_runner runs it
# (start, learn with session_learning, track, shut down) and session_report leaves the sidecar
# and the report; session_display is what the user sees; session_cli is the command line. The
# names below are the public ones, imported as ``skin_bringup.session.<name>``.

from skin_bringup.session.session_cli import (
    default_experiment,
    main,
    overrides,
    parse_arguments,
    run_session,
    session_folder,
)
from skin_bringup.session.session_display import Display, print_summary
from skin_bringup.session.session_learning import CALL_TIMEOUT
from skin_bringup.session.session_plan import (
    driver_settings,
    node_checkers,
    plan,
    preflight,
    profile_duration,
    sim_time,
    sim_truth,
)
from skin_bringup.session.session_report import Phase, REPORT_TIMEOUT, SIDECAR
from skin_bringup.session.session_runner import (
    ENABLE_TIMEOUT,
    EXIT_CONFIGURATION,
    EXIT_FAILED,
    EXIT_OK,
    FIRST_KINDS,
    Session,
    STOP_STAGES,
)

__all__ = [
    'CALL_TIMEOUT', 'Display', 'ENABLE_TIMEOUT', 'EXIT_CONFIGURATION', 'EXIT_FAILED', 'EXIT_OK',
    'FIRST_KINDS', 'Phase', 'REPORT_TIMEOUT', 'SIDECAR', 'STOP_STAGES', 'Session',
    'default_experiment', 'driver_settings', 'main', 'node_checkers', 'overrides',
    'parse_arguments', 'plan', 'preflight', 'print_summary', 'profile_duration', 'run_session',
    'session_folder', 'sim_time', 'sim_truth',
]
