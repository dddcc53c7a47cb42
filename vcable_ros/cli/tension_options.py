"""The cable-tension options every command shares (interfaces.md, "Tensions from the command
line"): --mass, --inertia, --gravity=GX,GY, --tension-min, --tension-max, each overriding the
ik_node parameter of the same name; and the parameters an offline tool starts from."""

import argparse

from ..params import defaults, load_params_file

# ik_node parameters with an option of their own: --tension-min sets tension_min.
NAMES = ('mass', 'inertia', 'gravity', 'tension_min', 'tension_max')


def _pair(text):
    """GX,GY -> [gx, gy]; finiteness is the parameter check's."""
    try:
        gx, gy = (float(v) for v in text.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected GX,GY (two numbers), got {text!r}') from None
    return [gx, gy]


def add_to(parser, switch=None):
    """The five options in their own group; `switch` (e.g. '--tensions', with its help) is
    the opt-in flag they need."""
    group = parser.add_argument_group(
        'cable tensions', 'docs/model.md section 6; each option overrides the ik_node parameter '
        'of the same name')
    if switch:
        flag, text = switch
        group.add_argument(flag, action='store_true', help=text)
    group.add_argument('--mass', type=float, metavar='KG', help='platform mass (default 1.0)')
    group.add_argument('--inertia', type=float, metavar='KGM2',
                       help='platform inertia about its centre (default 0.02)')
    group.add_argument('--gravity', type=_pair, metavar='GX,GY',
                       help='gravity in the base frame, m/s^2 (default 0,0); write '
                            '--gravity=GX,GY, since a value may start with a minus')
    group.add_argument('--tension-min', type=float, metavar='N', help='default 1.0')
    group.add_argument('--tension-max', type=float, metavar='N', help='default 100.0')
    return group


def given(args):
    """The tension options on the command line, as the user spelt them."""
    return [f'--{name.replace("_", "-")}' for name in NAMES if getattr(args, name) is not None]


def apply(args, values):
    """`values` (ik_node parameters) with the given options put in."""
    return {**values, **{name: getattr(args, name) for name in NAMES
                         if getattr(args, name) is not None}}


def node_values(args, names=()):
    """(ik_node values, trajectory_node values) an offline tool starts from: the sections of
    `args.params_file`, else the defaults, with the tension options and the options `names`
    (those given) put in the ik_node's; unchecked (params.validate)."""
    if args.params_file:
        ik_values = load_params_file(args.params_file, 'ik_node')
        motion = load_params_file(args.params_file, 'trajectory_node')
    else:
        ik_values, motion = defaults('ik_node'), defaults('trajectory_node')
    chosen = {name: getattr(args, name) for name in names if getattr(args, name) is not None}
    return {**apply(args, ik_values), **chosen}, motion
