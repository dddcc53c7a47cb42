"""A recorded run drawn in the paper's Fig. 10 layout (vcable_plot).

Three rows (cable length, velocity, acceleration) against time, both cables;
the recorded setpoints (solid) over the model recomputed from the recorded
phases with the bag's configuration (dashed); the measured winch lengths where
recorded; outside the winch limits shaded.  Each curve is drawn at the time its
values belong to: a phase and a measured state at their stamps, a setpoint at the
time it is due, stamp + time_from_start (it is the model at that time,
interfaces.md "Timing for controllers"; drawn at its stamp it would lead the model
by the lookahead).  Phases the configuration refuses
show as gaps in the recorded curves.  With `tensions`, a fourth row: the cable tensions
the model asks for at the recorded phases (docs/model.md section 6), the tension box
shaded outside, the phases without a taut pair marked.
"""

import numpy as np

from ..contract import CABLE_SETPOINTS, PHASE, STATES
from .errors import BagError

COLORS = ('tab:blue', 'tab:red')


def plot(bag, config, output, title=None, tensions=False):
    """Draw the figure (`figure`) into the file `output`."""
    fig = figure(bag, config, title, tensions)
    import matplotlib.pyplot as plt  # after figure() chose the Agg backend

    fig.savefig(output, dpi=110)
    plt.close(fig)


def figure(bag, config, title=None, tensions=False):
    """The matplotlib Figure: its axes' lines labelled 'cable N model', 'cable N recorded',
    'winch N measured' (and 'cable N tension')."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    phases = bag.trajectories.get(PHASE)
    setpoints = bag.trajectories.get(CABLE_SETPOINTS)
    if phases is None or not len(phases):
        raise BagError(f'{bag.path}: no {PHASE} messages to plot')
    t0 = phases.stamp_ns[phases.well_formed].min() if phases.well_formed.any() else 0
    ok = phases.well_formed
    model = config.model.batch(phases.positions[ok, 0], phases.velocities[ok, 0],
                               phases.accelerations[ok, 0])
    t_model = (phases.stamp_ns[ok] - t0) * 1e-9
    limits = config.limits
    bands = (('length (m)', limits.length_min, limits.length_max),
             ('velocity (m/s)', -limits.speed_max, limits.speed_max),
             ('acceleration (m/s$^2$)', -limits.accel_max, limits.accel_max))
    fig, axes = plt.subplots(4 if tensions else 3, 1, sharex=True,
                             figsize=(8, 12 if tensions else 9), constrained_layout=True)
    for row, (ax, (label, low, high)) in enumerate(zip(axes, bands)):
        for c in (0, 1):
            ax.plot(t_model, model[row][:, c], '--', color=COLORS[c], lw=1.0, alpha=0.8,
                    label=f'cable {c + 1} model')
            if setpoints is not None and len(setpoints):
                well_formed = setpoints.well_formed
                due_ns = setpoints.stamp_ns + setpoints.from_start_ns
                t = (due_ns[well_formed] - t0) * 1e-9
                values = (setpoints.positions, setpoints.velocities,
                          setpoints.accelerations)[row][well_formed, c].copy()
                # A gap of refused phases stays a gap: a step over 3x the median step
                # (any rate_hz).
                steps = np.diff(t)
                positive = steps[steps > 0]
                gap = 3 * float(np.median(positive)) if len(positive) else np.inf
                gaps = np.flatnonzero(steps > gap) + 1
                ax.plot(np.insert(t, gaps, np.nan), np.insert(values, gaps, np.nan), '-',
                        color=COLORS[c], lw=1.8, alpha=0.6, label=f'cable {c + 1} recorded')
            state = bag.states.get(STATES[c])
            if row < 2 and state is not None and len(state):
                measured = (state.positions, state.velocities)[row][:, 0]
                ax.plot((state.stamp_ns - t0) * 1e-9, measured, ':', color=COLORS[c], lw=1.0,
                        label=f'winch {c + 1} measured')
        lo, hi = ax.get_ylim()
        span = max(hi, high) - min(lo, low)
        top, bottom = max(hi, high) + 0.05 * span, min(lo, low) - 0.05 * span
        ax.axhspan(high, top, color='0.6', alpha=0.3, lw=0)
        ax.axhspan(bottom, low, color='0.6', alpha=0.3, lw=0, label='outside winch limits')
        ax.set_ylim(bottom, top)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    if tensions:
        _tension_row(axes[3], config, t_model, phases, ok)
    axes[0].legend(loc='upper right', fontsize=7, ncol=2)
    axes[-1].set_xlabel('time (s); setpoints at the time they are due, stamp + time_from_start')
    fig.suptitle(title or f'{bag.path.name}: cable setpoints, recorded vs model '
                          f'({config.values.get("preset", "?")}, {config.geometry.orientation})')
    return fig


def _tension_row(ax, config, t, phases, ok):
    """The model's reported tensions at the recorded phases; slack phases marked."""
    out = config.tensions.batch(phases.positions[ok, 0], phases.velocities[ok, 0],
                                phases.accelerations[ok, 0])
    dynamics = config.tensions.dynamics
    for c, tension in enumerate((out.tension1, out.tension2)):
        ax.plot(t, tension, '-', color=COLORS[c], lw=1.4, label=f'cable {c + 1} tension')
    slack = ~out.feasible
    ax.fill_between(t, 0, 1, where=slack, color='tab:red', alpha=0.25, lw=0,
                    transform=ax.get_xaxis_transform(),
                    label=f'no taut pair ({100 * slack.mean():.1f} % of the phases)')
    low, high = dynamics.tension_min, dynamics.tension_max
    span = high - low
    ax.axhspan(high, high + 0.05 * span, color='0.6', alpha=0.3, lw=0)
    ax.axhspan(low - 0.05 * span, low, color='0.6', alpha=0.3, lw=0,
               label='outside the tension box')
    ax.set_ylim(low - 0.05 * span, high + 0.05 * span)
    gx, gy = dynamics.gravity
    ax.set_ylabel('tension (N)')
    ax.set_title(f'model tensions: mass {dynamics.mass:g} kg, inertia {dynamics.inertia:g} '
                 f'kg m$^2$, gravity ({gx:g}, {gy:g}) m/s$^2$', fontsize=9)
    ax.legend(loc='upper right', fontsize=7, ncol=2)
    ax.grid(True, alpha=0.3)
