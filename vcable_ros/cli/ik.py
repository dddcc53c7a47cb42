"""vcable_ik: setpoints of both cables over one cycle, as CSV on standard output."""

import argparse
import sys

import numpy as np

from ..kinematics import ORIENTATIONS, PRESETS, CableModel
from ..params import ParameterError, defaults, geometry_from, load_params_file, profile_from
from ..profiles import PROFILES
from .pipe import write_to_pipe

HEADER = 't,phase,l1,l2,l1_dot,l2_dot,l1_ddot,l2_ddot'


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
    parser.add_argument('--profile', choices=PROFILES, help='phase rate profile')
    return parser


def cycle_setpoints(geometry_values, motion_values, samples):
    """(t, α, lengths, speeds, accels) over one cycle of the configured profile."""
    profile = profile_from({**motion_values, 'cycles': 1})
    t = np.linspace(0.0, profile.duration, samples)
    alpha, alpha_dot, alpha_ddot = profile.batch(t)
    lengths, speeds, accels = CableModel(geometry_from(geometry_values)).batch(
        alpha, alpha_dot, alpha_ddot)
    return t, alpha, lengths, speeds, accels


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.samples < 2:
        parser.error(f'--samples must be at least 2, got {args.samples}')
    try:
        if args.params_file:
            geometry = load_params_file(args.params_file, 'ik_node')
            motion = load_params_file(args.params_file, 'trajectory_node')
        else:
            geometry, motion = defaults('ik_node'), defaults('trajectory_node')
        for name in ('preset', 'orientation'):
            if getattr(args, name) is not None:
                geometry[name] = getattr(args, name)
        for name in ('period', 'profile'):
            if getattr(args, name) is not None:
                motion[name] = getattr(args, name)
        t, alpha, lengths, speeds, accels = cycle_setpoints(geometry, motion, args.samples)
    except ParameterError as error:
        parser.error(str(error))
    table = np.column_stack((t, alpha, lengths, speeds, accels))

    def write():
        sys.stdout.write(HEADER + '\n')
        np.savetxt(sys.stdout, table, delimiter=',', fmt='%.17g')

    write_to_pipe(write)       # `vcable_ik | head` is not an error
    return 0


if __name__ == '__main__':
    sys.exit(main())
