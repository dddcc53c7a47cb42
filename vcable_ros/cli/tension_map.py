"""vcable_tension_map -o FILE.png: where the cables can drive the cycle, for every preset and
orientation (docs/model.md section 6).

One row per (preset, orientation).  Left: phase × cycle period at a constant rate
α̇ = 2π/T (α̈ = 0), taut-feasible or not, with the configured period marked.  Right:
J_1 = ∂l_1/∂α and J_2 against phase, the stretches where J_1 J_2 > 0 (both cables pull α
the same way: no antagonism) shaded, the drive singularities J_i = 0 marked.
"""

import argparse
import sys

import numpy as np

from ..dynamics import TensionModel, same_sense_fraction
from ..kinematics import ORIENTATIONS, PRESETS
from ..params import (
    ParameterError,
    dynamics_from,
    geometry_from,
    validate,
)
from . import tension_options

PHASES = 721           # map columns
FINE = 20000           # phases for the fractions in the titles
PERIODS = 241
FEASIBLE, INFEASIBLE, SAME_SENSE = '#b7dfb0', '#d9534f', '#f2c4c2'
COLORS = ('tab:blue', 'tab:red')


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_tension_map',
        description='Draw where a taut pair of cable tensions exists over phase and cycle '
                    'period, and the antagonism sign J1*J2 and drive singularities J_i = 0, '
                    'for every geometry preset and orientation model (docs/model.md).')
    parser.add_argument('-o', '--output', required=True, metavar='FILE.png', help='image to write')
    parser.add_argument('--params-file', metavar='F',
                        help='ROS 2 params file: ik_node geometry (m, n, centre) and tension '
                             'parameters, trajectory_node period; default: built-in defaults')
    parser.add_argument('--periods', type=float, nargs=2, default=(1.0, 100.0),
                        metavar=('MIN', 'MAX'), help='cycle periods to map, s (default 1 100)')
    tension_options.add_to(parser)
    return parser


def feasibility(geometry, dynamics, phases, periods):
    """The tension analysis on the grid periods (rows) × phases (columns), constant rate."""
    rate = 2.0 * np.pi / periods[:, None]
    return TensionModel(geometry, dynamics).batch(phases[None, :], rate, 0.0)


def singularities(phases, J):
    """Phases where J = 0: on a sample (to rounding), or between two samples of opposite
    sign (linear interpolation).  "On a sample" is a decision, not an accuracy: J's rounding
    (10 roundings of the lengths' size, and α's 2π·eps times |J'|: ~1e-14 of its peak) and
    its change over one sample (|J'| · 2π/720, ~1e-2 of the peak) bracket 1e-12 widely."""
    on = np.abs(J) <= 1e-12 * np.max(np.abs(J))
    k = np.flatnonzero((np.sign(J[:-1]) * np.sign(J[1:]) < 0) & ~on[:-1] & ~on[1:])
    between = phases[k] - J[k] * (phases[k + 1] - phases[k]) / (J[k + 1] - J[k])
    return np.sort(np.concatenate((phases[on], between)))


def draw(ik_values, period, periods, output):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    dynamics = dynamics_from(ik_values)
    phases = np.linspace(0.0, 2.0 * np.pi, PHASES)
    grid = np.geomspace(periods[0], periods[1], PERIODS)
    cases = [(p, o) for p in PRESETS for o in ORIENTATIONS]
    fig, axes = plt.subplots(len(cases), 2, figsize=(13, 3.1 * len(cases)), sharex=True,
                             constrained_layout=True, gridspec_kw={'width_ratios': (1.15, 1)})
    for row, (preset, orientation) in enumerate(cases):
        geometry = geometry_from({**ik_values, 'preset': preset, 'orientation': orientation})
        out = feasibility(geometry, dynamics, phases, grid)
        fine = np.arange(FINE) * (2.0 * np.pi / FINE)
        infeasible = np.mean(~TensionModel(geometry, dynamics).batch(
            fine, 2.0 * np.pi / period, 0.0).feasible)
        left, right = axes[row]
        left.pcolormesh(phases, grid, out.feasible.astype(float), shading='nearest',
                        cmap=ListedColormap([INFEASIBLE, FEASIBLE]), vmin=0, vmax=1,
                        rasterized=True)
        left.set_yscale('log')
        left.axhline(period, color='k', ls='--', lw=1.0)
        left.text(0.05, period * 1.08, f'T = {period:g} s: no taut pair on '
                  f'{100 * infeasible:.1f} % of the cycle', fontsize=9, va='bottom',
                  bbox=dict(facecolor='white', alpha=0.8, lw=0, pad=1.5))
        left.set_ylabel('cycle period T (s)')
        left.set_title(f'{preset} / {orientation}: taut tensions exist?', fontsize=10,
                       loc='left', fontweight='bold')
        J = np.stack((out.J1[0], out.J2[0]))
        same = J[0] * J[1] > 0
        right.fill_between(phases, 0, 1, where=same, color=SAME_SENSE, step='mid',
                           transform=right.get_xaxis_transform(), lw=0)
        for i in (0, 1):
            right.plot(phases, J[i], color=COLORS[i], lw=1.6)
            zeros = singularities(phases, J[i])
            right.plot(zeros, np.zeros_like(zeros), 'o', ms=6, mfc='white', mec=COLORS[i],
                       mew=1.8)
        right.axhline(0.0, color='k', lw=0.6)
        right.set_ylabel(r'$J_i = \partial l_i / \partial\alpha$ (m/rad)')
        right.set_title(f'{preset} / {orientation}: $J_1 J_2 > 0$ on '
                        f'{100 * same_sense_fraction(geometry):.1f} % of the cycle',
                        fontsize=10, loc='left', fontweight='bold')
    for ax in axes[-1]:
        ax.set_xlabel('ellipse phase α (rad)')
        ax.set_xticks(np.arange(5) * np.pi / 2, ['0', 'π/2', 'π', '3π/2', '2π'])
    fig.legend(handles=[
        Patch(color=FEASIBLE, label='a taut pair exists'),
        Patch(color=INFEASIBLE, label='no taut pair (a cable would go slack)'),
        Line2D([], [], color='k', ls='--', label='configured period'),
        Line2D([], [], color=COLORS[0], label='$J_1$'),
        Line2D([], [], color=COLORS[1], label='$J_2$'),
        Patch(color=SAME_SENSE, label='$J_1 J_2 > 0$: both cables pull α one way'),
        Line2D([], [], ls='', marker='o', mfc='white', mec='k', label='drive singularity '
               '$J_i = 0$')], loc='outside lower center', ncol=4, fontsize=9, frameon=False)
    gx, gy = dynamics.gravity
    fig.suptitle(f'Cable tension feasibility at constant rate: mass {dynamics.mass:g} kg, '
                 f'inertia {dynamics.inertia:g} kg·m², gravity ({gx:g}, {gy:g}) m/s², '
                 f'tensions {dynamics.tension_min:g}…{dynamics.tension_max:g} N', fontsize=11)
    fig.savefig(output, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    low, high = args.periods
    if not (np.isfinite(low) and np.isfinite(high) and 0 < low < high):
        parser.error(f'--periods must be 0 < MIN < MAX, got {low:g} {high:g}')
    try:
        ik_values, motion = tension_options.node_values(args)
        draw(validate('ik_node', ik_values), motion['period'], (low, high), args.output)
    except ParameterError as error:
        parser.error(str(error))
    except OSError as error:
        parser.error(f'cannot write {args.output}: {error.strerror}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
