"""vcable_plot BAG -o FILE.png: a recorded run in the paper's Fig. 10 layout (bag/figure.py);
--animate FILE.gif: its motion, the mechanism at the recorded phases (bag/animation.py)."""

import argparse
import sys

import numpy as np

from ..bag.animation import animate
from ..bag.config import load_config, with_overrides
from ..bag.errors import BagError, UsageError
from ..bag.figure import plot
from ..bag.reader import read_bag
from ..contract import PHASE
from . import tension_options


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_plot',
        description='Draw a recorded run as a PNG in the layout of the paper\'s Fig. 10: '
                    'length, velocity and acceleration of both cables, recorded against the '
                    'model, winch limits shaded; and/or its motion as an animated GIF.')
    parser.add_argument('bag', help='bag directory')
    parser.add_argument('-o', '--output', help='PNG file to write')
    parser.add_argument('--animate', metavar='FILE.gif',
                        help='write the mechanism\'s motion at the recorded phases as a GIF')
    parser.add_argument('--frames', type=int, default=60,
                        help='GIF frames, evenly spaced over the run (default 60)')
    parser.add_argument('--fps', type=float, default=12.0,
                        help='GIF frames per second (default 12)')
    parser.add_argument('--params-file', help='the run\'s params file instead of the bag\'s '
                        'vcable_config')
    parser.add_argument('--namespace', help='namespace of the topics (default: from the bag)')
    parser.add_argument('--title', help='figure title')
    tension_options.add_to(parser, (
        '--tensions', 'add a row with the cable tensions the model asks for at the recorded '
        'phases (docs/model.md section 6), with the run\'s dynamics or the options below'))
    return parser


def recorded_phases(bag):
    """(stamps, phases) of the bag's well-formed, finite phases in stamp order."""
    phases = bag.trajectories.get(PHASE)
    if phases is None or not len(phases):
        raise BagError(f'{bag.path}: no {PHASE} messages to animate')
    alpha = phases.positions[:, 0]
    ok = phases.well_formed & np.isfinite(alpha)
    if not ok.any():
        raise BagError(f'{bag.path}: no well-formed {PHASE} message to animate')
    order = np.argsort(phases.stamp_ns[ok], kind='stable')
    return phases.stamp_ns[ok][order], alpha[ok][order]


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.output is None and args.animate is None:
        parser.error('give -o FILE.png, --animate FILE.gif, or both')
    if args.animate is not None and not args.animate.lower().endswith('.gif'):
        parser.error(f'--animate writes a GIF: give a FILE.gif, not {args.animate}')
    if args.frames < 2 or not 0 < args.fps <= 100:
        parser.error('--frames must be at least 2 and --fps in (0, 100]')
    written = None
    try:
        if tension_options.given(args) and not args.tensions:
            raise UsageError(f'{", ".join(tension_options.given(args))} need --tensions')
        bag = read_bag(args.bag, namespace=args.namespace)
        config = with_overrides(load_config(bag, args.params_file),
                                tension_options.apply(args, {}))
        if args.output is not None:
            written = args.output
            plot(bag, config, args.output, args.title, args.tensions)
        if args.animate is not None:
            written = args.animate
            animate(config.model, *recorded_phases(bag), args.animate, frames=args.frames,
                    fps=args.fps, title=args.title or bag.path.name)
    except (BagError, UsageError) as error:
        print(f'vcable_plot: error: {error}', file=sys.stderr)
        return 2
    except OSError as error:
        print(f'vcable_plot: error: cannot write {written}: {error.strerror}', file=sys.stderr)
        return 2
    for path in (args.output, args.animate):
        if path is not None:
            print(f'vcable_plot: wrote {path}')
    return 0
