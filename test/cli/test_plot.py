"""vcable_plot draws a recorded bag as a PNG or its motion as a GIF; a missing or corrupt bag
is one line and exit 2."""

import shutil

import numpy as np
import pytest
from PIL import Image

from support.bags import rewrite
from support.package_files import ROOT
from vcable_ros.bag.animation import DPI, FIGURE_INCHES, animate
from vcable_ros.bag.config import load_config
from vcable_ros.bag.figure import figure
from vcable_ros.bag.reader import read_bag
from vcable_ros.cli import plot
from vcable_ros.contract import CABLE_SETPOINTS, PHASE


def test_plot_writes_png(tmp_path):
    out = tmp_path / 'fig.png'
    assert plot.main([str(ROOT / 'bags' / 'paper_eq20'), '-o', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert plot.main([str(tmp_path / 'nowhere'), '-o', str(out)]) == 2


def gif_frames(path):
    with Image.open(path) as image:
        assert image.format == 'GIF'
        frames = []
        for k in range(image.n_frames):
            image.seek(k)
            frames.append(np.asarray(image.convert('RGB')))
        return image.size, frames


def test_animate_writes_the_bags_motion_as_a_gif(tmp_path):
    """A multi-frame GIF of the bag's motion; its first frame is the mechanism at the bag's
    first phase, as bag/animation.py draws it (whose pixels bag/test_animation.py checks
    against the model)."""
    bag_path = ROOT / 'bags' / 'paper_eq20'
    out = tmp_path / 'run.gif'
    assert plot.main([str(bag_path), '--animate', str(out), '--frames', '8']) == 0
    size, frames = gif_frames(out)
    assert len(frames) == 8 and size == (FIGURE_INCHES[0] * DPI, FIGURE_INCHES[1] * DPI)
    assert any(np.any(frames[k] != frames[0]) for k in range(1, 8))   # it moves
    bag = read_bag(bag_path)
    stamps, phases = plot.recorded_phases(bag)
    assert len(stamps) > 1000 and np.all(np.diff(stamps) >= 0)
    again = tmp_path / 'first.gif'
    drawn = animate(load_config(bag).model, stamps, phases, again, frames=8,
                    title=bag_path.name)
    assert drawn.phases[0] == phases[0]
    assert np.array_equal(gif_frames(again)[1][0], frames[0])


@pytest.mark.parametrize('args, message', [
    (['--animate', 'x.png'], 'writes a GIF'),
    (['--animate', 'x.gif', '--frames', '1'], '--frames must be at least 2'),
    ([], 'give -o FILE.png, --animate FILE.gif'),
])
def test_animate_usage_errors(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        plot.main([str(ROOT / 'bags' / 'paper_eq20'), *args])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_animate_refuses_a_corrupt_bag_in_one_line(tmp_path, capsys):
    bag = tmp_path / 'corrupt'
    shutil.copytree(ROOT / 'bags' / 'paper_eq20', bag)
    mcap = next(bag.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])
    out = tmp_path / 'run.gif'
    assert plot.main([str(bag), '--animate', str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('vcable_plot: error: ') and err.count('\n') == 1
    assert 'Traceback' not in err and not out.exists()


def test_plot_with_tensions(tmp_path, capsys):
    out = tmp_path / 'tensions.png'
    assert plot.main([str(ROOT / 'bags' / 'default'), '-o', str(out), '--tensions',
                      '--gravity=0,-9.81']) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    plain = tmp_path / 'plain.png'
    assert plot.main([str(ROOT / 'bags' / 'default'), '-o', str(plain)]) == 0
    assert out.stat().st_size > plain.stat().st_size     # the fourth row
    capsys.readouterr()
    assert plot.main([str(ROOT / 'bags' / 'default'), '-o', str(out), '--mass', '2']) == 2
    assert plot.main([str(ROOT / 'bags' / 'default'), '-o', str(out), '--tensions',
                      '--tension-min', '-1']) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == ['vcable_plot: error: --mass need --tensions',
                   'vcable_plot: error: tension_min must be in [0.0, 1000000.0], got -1.0']


def test_setpoints_are_drawn_at_their_due_time(tmp_path):
    """A copy of bags/default whose phases run at constant α̈, stamped every 10 ms, and whose
    setpoints are the model at stamp + time_from_start (0.2 s, 20 phase periods): where
    extrapolating by the lookahead is exact (interfaces.md, "Timing for controllers").  In
    the figure's data each recorded point lies on a vertex of the model curve, the phase
    stamped at its due time, with the same values."""
    source = ROOT / 'bags' / 'default'
    model = load_config(read_bag(source)).model
    period_ns, lookahead_ns = 10_000_000, 200_000_000
    start_ns = 1_700_000_000_000_000_000
    omega, accel = 0.3, 0.01          # rad/s, rad/s^2

    def phase(t_ns):
        t = t_ns * 1e-9
        return omega * t + accel * t * t / 2, omega + accel * t, accel

    # Setpoints the recorder got before the first phase it got (an approach while its
    # phase reader was still matching) are left out: one setpoint per phase.
    recorded = read_bag(source).trajectories
    early = int((recorded[CABLE_SETPOINTS].stamp_ns < recorded[PHASE].stamp_ns[0]).sum())

    def edit(topic, index, msg):
        if topic not in (PHASE, CABLE_SETPOINTS):
            return None
        if topic == CABLE_SETPOINTS:
            if index < early:
                return False
            index -= early
        stamp_ns = start_ns + index * period_ns
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        point = msg.points[0]
        if topic == PHASE:
            values = [np.array([v]) for v in phase(index * period_ns)]
        else:
            point.time_from_start.sec, point.time_from_start.nanosec = 0, lookahead_ns
            values = [v.reshape(2) for v in model.batch(*phase(index * period_ns
                                                                + lookahead_ns))]
        point.positions, point.velocities, point.accelerations = values
        return None
    bag = read_bag(rewrite(source, tmp_path / 'constant_accel', edit))
    fig = figure(bag, load_config(bag))
    due_after_the_last_phase = lookahead_ns // period_ns
    # Equal up to the rounding of numpy's cos/sin (vector and scalar paths differ by an ulp
    # or so), of order 1e-16 m on lengths of order 1 m; the bug, a point drawn at its
    # stamp, is off by l̇ times the lookahead, centimetres.
    tolerance = 1e-12
    for row, ax in enumerate(fig.axes[:3]):
        lines = {line.get_label(): line for line in ax.get_lines()}
        for c in (1, 2):
            recorded, drawn_model = lines[f'cable {c} recorded'], lines[f'cable {c} model']
            t, values = (np.asarray(a, float) for a in recorded.get_data())
            t, values = t[np.isfinite(t)], values[np.isfinite(t)]
            t_model, model_values = (np.asarray(a, float) for a in drawn_model.get_data())
            at = np.searchsorted(t_model, t)
            on_vertex = at < len(t_model)
            assert on_vertex.sum() == len(t) - due_after_the_last_phase, (row, c)
            assert np.array_equal(t_model[at[on_vertex]], t[on_vertex]), (row, c)
            error = np.abs(model_values[at[on_vertex]] - values[on_vertex])
            assert error.max() <= tolerance, (row, c, error.max())
