"""vcable_mobility: the mobility report of a mechanism file or of one of the paper's mechanisms."""

import argparse
import json
import math
import sys

from ..kinematics import PRESETS
from ..mechanism import MechanismError, analyse, load_mechanism
from ..paper_mechanisms import BUILDERS, DEFAULT_PHASE, build
from ..params import ParameterError, defaults, geometry_from, load_params_file
from ..screws import RANK_RTOL
from .pipe import write_to_pipe


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_mobility',
        description='Mobility of a mechanism from its geometry: every term of the modified '
                    'Grubler-Kutzbach formula, the platform twists and constraint wrenches, by '
                    'loop closure and by the constraint-screw method (docs/mobility.md). '
                    'MECHANISM is a YAML file (format: docs/design/mechanisms.md) or a built-in '
                    f'name ({", ".join(BUILDERS)}) built from the geometry at --phase.')
    parser.add_argument('mechanism', metavar='MECHANISM',
                        help=f'mechanism file (.yaml) or {" | ".join(BUILDERS)}')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    parser.add_argument('--phase', type=float, default=DEFAULT_PHASE, metavar='ALPHA',
                        help='built-in mechanisms: ellipse phase in rad '
                             f'(default {DEFAULT_PHASE})')
    parser.add_argument('--params-file', metavar='F',
                        help='built-in mechanisms: geometry from this ROS 2 params file '
                             '(e.g. config/vcable.yaml)')
    parser.add_argument('--preset', choices=(*PRESETS, 'custom'),
                        help='built-in mechanisms: anchors/attachments preset')
    parser.add_argument('--rtol', type=float, default=RANK_RTOL,
                        help='relative singular-value threshold for ranks '
                             f'(default {RANK_RTOL:g})')
    return parser


def _number(value):
    return 'none' if value is None else f'{value:.3g}'


def _vector(values):
    return '(' + ', '.join(f'{v:.6g}' for v in values) + ')'


def _screw(row):
    return '(' + ', '.join(f'{v:.6g}' for v in row[:3]) + '; ' + \
        ', '.join(f'{v:.6g}' for v in row[3:]) + ')'


def format_report(report):
    """The readable table."""
    gap = report['singular_values']
    still = '   (instantaneously still: a singular configuration)' if report['platform_still'] \
        else ''
    lines = [
        f"mechanism            {report['name']}",
        f"dof (M)              {report['dof']}   motion {report['motion']}",
        f"platform dof         {report['platform_dof']}{still}",
        f"bodies n             {report['bodies']}",
        f"joints g             {report['joints']}",
        f"joint freedoms F     {report['joint_freedoms']}",
        f"loops L              {report['loops']}",
        f"common constraints   {report['common_constraints']}   (lambda; order d = "
        f"{report['order']})",
        f"redundant v          {report['redundant_constraints']}",
        f"local dof zeta       {report['local_dof']}",
        f"G-K classic          {report['gk_classic']}   6(n-g-1)+F",
        f"G-K modified         {report['gk_modified']}   d(n-g-1)+F+v-zeta",
        f"singular values      smallest kept {_number(gap['smallest_kept'])}, largest dropped "
        f"{_number(gap['largest_dropped'])}   (relative to the largest)",
        f"singular             {'yes' if report['singular'] else 'no'}",
    ]
    for axis in report['axes']:
        where = f" through {_vector(axis['point'])}" if axis['point'] is not None else ''
        pitch = f", pitch {axis['pitch']:.6g} m/rad" if 'pitch' in axis else ''
        lines.append(f"axis                 {axis['kind']} along {_vector(axis['direction'])}"
                     f"{where}{pitch}")
    lines += [f'platform twist       {_screw(t)}' for t in report['platform_twists']]
    lines += [f'constraint wrench    {_screw(w)}' for w in report['constraint_wrenches']]
    method = report['constraint_method']
    lines.append(f"constraint method    {len(method['limbs'])} limbs, constraint rank "
                 f"{method['constraint_rank']}, platform dof {method['platform_dof']}, "
                 f"{'agrees' if method['agrees_with_loop_closure'] else 'DISAGREES'} with "
                 f"loop closure")
    lines += [f'warning              {w}' for w in report['warnings']]
    if 'phase' in report:
        lines.insert(1, f"phase                {report['phase']:.6g} rad")
    return '\n'.join(lines)


def _builtin(args):
    values = load_params_file(args.params_file, 'mobility_node') if args.params_file \
        else defaults('mobility_node')
    if args.preset is not None:
        values['preset'] = args.preset
    return build(args.mechanism, geometry_from(values), args.phase)


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if not math.isfinite(args.phase):
        parser.error(f'--phase must be a finite angle in rad, got {args.phase}')
    if not 0.0 < args.rtol < 1.0:   # NaN fails too
        parser.error(f'--rtol must be in (0, 1), got {args.rtol}')
    try:
        source = _builtin(args) if args.mechanism in BUILDERS else args.mechanism
        report = analyse(load_mechanism(source), rtol=args.rtol)
    except (MechanismError, ParameterError) as error:
        parser.exit(2, f'{parser.prog}: error: {error}\n')
    if args.mechanism in BUILDERS:
        report['phase'] = args.phase
    text = json.dumps(report, indent=2) if args.json else format_report(report)
    write_to_pipe(lambda: print(text))    # `vcable_mobility ... | head` is not an error
    return 0


if __name__ == '__main__':
    sys.exit(main())
