"""vcable_ik: setpoints of both cables over one cycle, as CSV on standard output."""

import argparse
import sys

import numpy as np

from ..dynamics import TensionModel
from ..kinematics import ORIENTATIONS, PRESETS, CableModel
from ..params import (
    ParameterError,
    dynamics_from,
    geometry_from,
    profile_from,
    validate,
)
from ..profiles import PHASE_PROFILES
from . import tension_options
from .pipe import write_to_pipe

HEADER = 't,phase,l1,l2,l1_dot,l2_dot,l1_ddot,l2_ddot'
TENSION_HEADER = 't1,t2,feasible'


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_ik',
        description='Print the cable length, velocity and acceleration setpoints of both cables '
                    'over one ellipse cycle as CSV (header: ' + HEADER + '). Values are the '
                    'analytic model of docs/model.md; options override the params file.')
    parser.add_argument('--params-file', metavar='F',
                        help='ROS 2 params file (e.g. config/vcable.yaml); '
                             'default: built-in defaults')
    parser.add_argument('--preset', choices=(*PRESETS, 'custom'), help='geometry preset')
    parser.add_argument('--orientation', choices=ORIENTATIONS, help='platform orientation model')
    parser.add_argument('--period', type=float, metavar='T', help='seconds per cycle')
    parser.add_argument('--samples', type=int, default=201, metavar='N',
                        help='rows, evenly spaced over the cycle, endpoints included '
                             '(default 201)')
    parser.add_argument('--profile', choices=PHASE_PROFILES, help='phase rate profile')
    tension_options.add_to(parser, (
        '--tensions', 'append ' + TENSION_HEADER + ': the taut tensions nearest the mid '
        'tensions (N, nan where none exists) and 1 or 0'))
    return parser


def cycle_table(ik_values, motion_values, samples, tensions=False):
    """The CSV rows over one cycle of the configured profile: t, α, lengths, speeds,
    accelerations, and with `tensions` the reported tensions and feasibility."""
    profile = profile_from({**motion_values, 'cycles': 1})
    t = np.linspace(0.0, profile.duration, samples)
    alpha, alpha_dot, alpha_ddot = profile.batch(t)
    geometry = geometry_from(ik_values)
    columns = [t, alpha, *CableModel(geometry).batch(alpha, alpha_dot, alpha_ddot)]
    if tensions:
        model = TensionModel(geometry, dynamics_from(ik_values))
        out = model.batch(alpha, alpha_dot, alpha_ddot)
        columns += [out.tension1, out.tension2, out.feasible]
    return np.column_stack(columns)


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.samples < 2:
        parser.error(f'--samples must be at least 2, got {args.samples}')
    if tension_options.given(args) and not args.tensions:
        parser.error(f'{", ".join(tension_options.given(args))} need --tensions')
    try:
        ik_values, motion = tension_options.node_values(args, ('preset', 'orientation'))
        for name in ('period', 'profile'):
            if getattr(args, name) is not None:
                motion[name] = getattr(args, name)
        table = cycle_table(validate('ik_node', ik_values), motion, args.samples, args.tensions)
    except ParameterError as error:
        parser.error(str(error))

    def write():
        sys.stdout.write(HEADER + (',' + TENSION_HEADER if args.tensions else '') + '\n')
        np.savetxt(sys.stdout, table, delimiter=',', fmt='%.17g')

    write_to_pipe(write)       # `vcable_ik | head` is not an error
    return 0


if __name__ == '__main__':
    sys.exit(main())
