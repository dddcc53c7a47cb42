"""vcable_validate BAG: recompute every setpoint of a recorded run and check the IK node's rules.

The checks are those of vcable_ros/bag/validator.py, on the bag's configuration (the
latched `vcable_config` message, or `--params-file`), the bag read in windows of
--window messages.  Exit 0 when every check passes, 1 on any violation, 2 on an
unreadable bag or a usage error (one line on stderr).
"""

import argparse
import math
import sys
import time

from ..bag.errors import BagError, UsageError
from ..bag.reader import WINDOW
from ..bag.report import print_report
from ..bag.validator import STATE_TOLERANCE, TIMING_SLACK, TOLERANCE, check_bag
from . import tension_options
from .pipe import write_to_pipe

EXIT_OK, EXIT_VIOLATION, EXIT_ERROR = 0, 1, 2


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_validate',
        description='Check a recorded vcable run: recompute every setpoint from the recorded '
                    'phases and the run\'s configuration, and check limits, stamps, refusals, '
                    'that every setpoint is a pose moving along the curve, the jerk between '
                    'setpoints, watchdog holds and winch tracking. Exit 0 if all pass, 1 on '
                    'a violation, 2 on an unreadable bag or a usage error.')
    parser.add_argument('bag', help='bag directory (rosbag2, mcap or sqlite3)')
    parser.add_argument('--params-file', help='the run\'s ROS 2 params file (ik_node section), '
                        'instead of the vcable_config recorded in the bag')
    parser.add_argument('--namespace', help='namespace of the topics (default: found from '
                        'the bag)')
    parser.add_argument('--tolerance', type=float, default=TOLERANCE,
                        help='setpoint against model (m, m/s, m/s^2), and a setpoint\'s '
                             'distance to the curve (m; on_curve derives its speed and '
                             'acceleration tolerances from it); default %(default)g')
    parser.add_argument('--state-tolerance', type=float, default=STATE_TOLERANCE,
                        help='winch state against setpoint (m; default %(default)g)')
    parser.add_argument('--timing-slack', type=float, default=TIMING_SLACK,
                        help='slack on the watchdog timing (s; default %(default)g)')
    parser.add_argument('--window', type=int, default=WINDOW,
                        help='messages read and checked at a time (bounds the memory; '
                             'default %(default)d)')
    parser.add_argument('--jerk-max', type=float, metavar='X',
                        help='the jerk check\'s jerk_max (m/s^3 per cable, a number or inf: '
                             'not checked) instead of the run\'s; a bag recorded before '
                             'jerk_max existed has none, and its jerk check says so')
    tension_options.add_to(parser, (
        '--tensions', 'also check that every phase sent to the winches has a pair of taut '
        'cable tensions (docs/model.md section 6), with the run\'s dynamics parameters or '
        'the options below'))
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    started = time.perf_counter()
    try:
        if tension_options.given(args) and not args.tensions:
            raise UsageError(f'{", ".join(tension_options.given(args))} need --tensions')
        if args.window < 1:
            raise UsageError(f'--window {args.window}: give at least 1 message')
        for option in ('tolerance', 'state_tolerance', 'timing_slack'):
            value = getattr(args, option)
            if not (math.isfinite(value) and value >= 0):   # NaN would pass every check
                raise UsageError(f'--{option.replace("_", "-")} {value}: give a finite '
                                 f'number >= 0')
        overrides = tension_options.apply(args, {})
        if args.jerk_max is not None:
            overrides['jerk_max'] = args.jerk_max
        bag, config, report, summary = check_bag(
            args.bag, args.params_file, args.namespace, args.tolerance, args.state_tolerance,
            args.timing_slack, args.window, overrides=overrides,
            tensions=args.tensions)
    except (BagError, UsageError) as error:
        print(f'vcable_validate: error: {error}', file=sys.stderr)
        return EXIT_ERROR
    elapsed = time.perf_counter() - started
    if not write_to_pipe(lambda: print_report(report, summary, bag, config, elapsed)):
        return EXIT_VIOLATION      # the reader left before the verdict
    return EXIT_VIOLATION if report.violations else EXIT_OK
