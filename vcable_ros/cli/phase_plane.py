"""vcable_phase_plane: the phase plane of one geometry and its winch limits (docs/phase_plane.md,
model.md "The phase plane"): the fastest cycle (second order and jerk-limited), the stop
curve, and whether a time law keeps both cables taut (and the scale of the winch limits it
would need).  `--json` prints the figures, `-o FIG.png` draws the plane."""

import argparse
import json
import math
import sys
from dataclasses import replace

import numpy as np

from ..curve_bounds import ACCEL_MARGIN, TWO_PI
from ..dynamics import TensionModel
from ..kinematics import ORIENTATIONS, PRESETS, CableModel
from ..params import (
    ParameterError,
    dynamics_from,
    geometry_from,
    limits_from,
    validate,
)
from ..phase_plane import PhasePlane, taut_scale, with_tensions
from ..profiles import PhaseProfile
from . import tension_options

PROG = 'vcable_phase_plane'
# ik_node parameters with an option of their own: --speed-max sets speed_max.
LIMIT_OPTIONS = ('speed_max', 'accel_max', 'length_min', 'length_max')
RATES = 160           # rows of the figure's taut shading
COLORS = {'speed': 'tab:orange', 'accel': 'tab:red', 'stop': 'k', 'jerk': 'tab:purple',
          'optimal': 'tab:blue', 'smooth': 'tab:green', 'constant': 'tab:olive'}
TAUT_SHADE = '#cfe8c9'


def _jerk(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number or inf, got {text!r}') from None
    if not value > 0:      # NaN too
        raise argparse.ArgumentTypeError(f'must be positive (inf: no jerk limit), got {text!r}')
    return value


def build_parser():
    parser = argparse.ArgumentParser(
        prog=PROG,
        description='The phase plane of a geometry and its winch limits (docs/phase_plane.md): '
                    'the time-optimal rest-to-rest cycle (second order and jerk-limited), the '
                    'stop curve, and whether a time law keeps both cables taut, with the '
                    'uniform scale of the winch limits it would need. Options override the '
                    'params file.')
    parser.add_argument('--params-file', metavar='F',
                        help='ROS 2 params file: geometry, limits and tension parameters from '
                             'the ik_node section, start_phase, direction and cycles from '
                             'trajectory_node; default: built-in defaults')
    parser.add_argument('--preset', choices=(*PRESETS, 'custom'), help='geometry preset')
    parser.add_argument('--orientation', choices=ORIENTATIONS, help='platform orientation model')
    for name, unit in zip(LIMIT_OPTIONS, ('m/s', 'm/s^2', 'm', 'm')):
        parser.add_argument(f'--{name.replace("_", "-")}', type=float, metavar='X',
                            help=f'the ik_node parameter {name} ({unit})')
    parser.add_argument('--jerk-max', type=_jerk, metavar='X',
                        help='cable jerk limit, m/s^3 per cable, a number or inf (default: the '
                             'ik_node parameter jerk_max where the params file has one, else inf)')
    parser.add_argument('--cycles', type=int, metavar='N',
                        help='cycles of the rest-to-rest motion (default: trajectory_node cycles)')
    parser.add_argument('--taut', action='store_true',
                        help='the tension box joins the passes: the cycle time and the stop '
                             'curve keep both cables taut')
    parser.add_argument('--json', action='store_true', help='print the figures as one JSON object')
    parser.add_argument('-o', '--output', metavar='FIG.png', help='draw the phase plane')
    tension_options.add_to(parser)
    return parser


def progress(message):
    print(f'{PROG}: {message}', file=sys.stderr, flush=True)


def configuration(args):
    """(ik_node values, trajectory_node values, jerk_max) from the params file and options."""
    ik_values, motion = tension_options.node_values(args, ('preset', 'orientation',
                                                           *LIMIT_OPTIONS))
    ik_values = validate('ik_node', ik_values)
    for name in ('speed_max', 'accel_max'):
        if not ik_values[name] > 0:
            raise ParameterError(f'{name} must be positive, got {ik_values[name]!r}')
    if args.cycles is not None:
        if args.cycles < 1:
            raise ParameterError(f'--cycles must be at least 1, got {args.cycles}')
        motion['cycles'] = args.cycles
    elif motion['cycles'] < 1:
        raise ParameterError('trajectory_node cycles is 0 (until stopped): give --cycles N '
                             'for a rest-to-rest motion')
    jerk = args.jerk_max if args.jerk_max is not None else float(ik_values.get('jerk_max',
                                                                              math.inf))
    return ik_values, motion, jerk


def whole_cycle_curvature(model, grid=4096):
    """The stream's former whole-cycle L2 (max |l″| over the cycle, widened by |l‴| over
    half a cell), for comparison with the stop curve per phase."""
    spacing = TWO_PI / grid
    d2 = np.abs(model.batch(np.arange(grid) * spacing, 1.0, 0.0)[2]).max(axis=1)
    return float(d2.max() + np.abs(np.diff(d2, append=d2[:1])).max() / 2)


def analyse(ik_values, motion, jerk_max, taut):
    """The figures of --json, and the planes the figure draws."""
    geometry = geometry_from(ik_values)
    model = CableModel(geometry)
    limits = limits_from(ik_values)
    tensions = TensionModel(geometry, dynamics_from(ik_values))
    period = 1.0 / ik_values['rate_hz']
    plane = PhasePlane(model, limits, jerk_max, period)
    taut_plane = with_tensions(plane, tensions)
    plane = taut_plane if taut else plane
    cycle_args = dict(start_phase=motion['start_phase'], direction=motion['direction'],
                      cycles=motion['cycles'])
    cycle = plane.optimal_cycle(**cycle_args)
    verdict = taut_plane.optimal_cycle(**cycle_args) if not taut else cycle
    out = {'preset': ik_values['preset'], 'orientation': ik_values['orientation'],
           'cycle_time': {'second_order': cycle.duration,
                          'jerk_limited': _duration(plane.jerk_cycle(cycle))},
           'stop_rate_min': plane.stop_rate_min(),
           'jerk_stop_rate_min': None if math.isinf(jerk_max) else plane.stop_rate_min(jerk=True),
           'old_stop_rate': math.sqrt(ACCEL_MARGIN * limits.accel_max
                                      / whole_cycle_curvature(model))}
    if cycle.off_lengths:
        out['reason'] = cycle.reason
        out['taut'] = {'feasible': False, 'empty_at': None, 'scale_needed': None}
    else:
        scale = taut_scale(taut_plane, cycle_args, progress)
        out['taut'] = {'feasible': verdict.duration is not None, 'empty_at': verdict.empty_at,
                       'scale_needed': scale}
        if verdict.reason:
            out['taut']['reason'] = verdict.reason
    return out, plane, taut_plane, cycle


def _duration(law):
    return None if law is None else law.duration


def seconds(value):
    return 'none' if value is None else f'{value:.3f} s'


def draw(out, plane, taut_plane, cycle, output):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    phases = plane.phases
    steepest = (np.abs(plane.d1) + plane.delta1).max(axis=1)
    speed_curve = plane.limits.speed_max / steepest
    accel_only = PhasePlane(plane.model, replace(plane.limits, speed_max=math.inf),
                            plane.jerk_max, plane.period)
    fig, ax = plt.subplots(figsize=(11, 6.2), constrained_layout=True)
    top = 1.15 * float(np.nanmax(np.minimum(speed_curve, 4.0)))
    rates = np.linspace(-top, top, RATES)
    shade = np.zeros((RATES, plane.grid))
    for direction, rows in ((1, rates >= 0), (-1, rates < 0)):
        shade[rows] = taut_plane.taut_exists(direction, rates[rows] ** 2).T
    ax.pcolormesh(phases, rates, shade, shading='nearest', cmap=ListedColormap(['white',
                  TAUT_SHADE]), vmin=0, vmax=1, rasterized=True)
    for sign in (1, -1):
        ax.plot(phases, sign * speed_curve, color=COLORS['speed'], lw=1.2)
        x_accel = accel_only.velocity_limit(sign, taut=False)[1]
        ax.plot(phases, sign * np.sqrt(np.maximum(x_accel, 0.0)), color=COLORS['accel'], lw=1.2)
        ax.plot(phases, sign * np.sqrt(plane.stop_curve(sign)), color=COLORS['stop'], lw=1.6)
        if math.isfinite(plane.jerk_max):
            ax.plot(phases, sign * np.sqrt(plane.jerk_stop_curve(sign)), color=COLORS['jerk'],
                    lw=1.2, ls='--')
    if cycle.rates is not None:
        ax.plot(np.mod(cycle.phases, 2 * np.pi), np.sign(cycle.phases[-1] - cycle.phases[0])
                * cycle.rates, '.', ms=1.2, color=COLORS['optimal'])
    for name in ('smooth', 'constant'):
        profile = PhaseProfile(profile=name)
        alpha, alpha_dot, _ = profile.batch(np.linspace(0.0, profile.duration, 2001))
        ax.plot(np.mod(alpha, 2 * np.pi), alpha_dot, '.', ms=1.0, color=COLORS[name])
    ax.axhline(0.0, color='k', lw=0.5)
    ax.set_xlim(0.0, 2 * np.pi)
    ax.set_ylim(-top, top)
    ax.set_xticks(np.arange(5) * np.pi / 2, ['0', 'π/2', 'π', '3π/2', '2π'])
    ax.set_xlabel('ellipse phase α (rad)')
    ax.set_ylabel('phase rate α̇ (rad/s)')
    lim = plane.limits
    times = out['cycle_time']
    ax.set_title(
        f'{out["preset"]} / {out["orientation"]}: speed_max {lim.speed_max:g} m/s, accel_max '
        f'{lim.accel_max:g} m/s², jerk_max {plane.jerk_max:g} m/s³, lengths '
        f'[{lim.length_min:g}, {lim.length_max:g}] m\nfastest cycle '
        f'{seconds(times["second_order"])} (jerk-limited {seconds(times["jerk_limited"])}); '
        f'stop rate ≥ {out["stop_rate_min"]:.3f} rad/s at every allowed phase (whole-cycle cap '
        f'{out["old_stop_rate"]:.3f}); taut: '
        f'{"yes" if out["taut"]["feasible"] else "no"}', fontsize=10, loc='left')
    handles = [Line2D([], [], color=COLORS['speed'], label='max velocity: speed'),
               Line2D([], [], color=COLORS['accel'], label='max velocity: acceleration'),
               Line2D([], [], color=COLORS['stop'], lw=1.6, label='stop curve (second order)'),
               Line2D([], [], color=COLORS['optimal'], label='time-optimal cycle'),
               Line2D([], [], color=COLORS['smooth'], label='smooth profile, 20 s'),
               Line2D([], [], color=COLORS['constant'], label='constant profile, 20 s'),
               Patch(color=TAUT_SHADE, label='a taut pair of tensions exists (some admissible α̈)')]
    if math.isfinite(plane.jerk_max):
        handles.insert(3, Line2D([], [], color=COLORS['jerk'], ls='--',
                                 label='stop curve with jerk (cruising)'))
    fig.legend(handles=handles, loc='outside lower center', ncol=4, fontsize=9, frameon=False)
    fig.savefig(output, dpi=100)
    plt.close(fig)


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (args.json or args.output):
        parser.error('nothing to do: give --json, -o FIG.png or both')
    try:
        ik_values, motion, jerk = configuration(args)
        out, plane, taut_plane, cycle = analyse(ik_values, motion, jerk, args.taut)
        if args.output:
            draw(out, plane, taut_plane, cycle, args.output)
    except ParameterError as error:
        parser.error(str(error))
    except OSError as error:
        parser.error(f'cannot write {args.output}: {error.strerror}')
    if args.json:
        print(json.dumps(out, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
