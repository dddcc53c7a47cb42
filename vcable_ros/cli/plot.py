"""vcable_plot BAG -o FILE.png: a recorded run in the paper's Fig. 10 layout (bag/figure.py)."""

import argparse
import sys

from ..bag.config import load_config
from ..bag.errors import BagError, UsageError
from ..bag.figure import plot
from ..bag.reader import read_bag


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_plot',
        description='Draw a recorded run as a PNG in the layout of the paper\'s Fig. 10: '
                    'length, velocity and acceleration of both cables, recorded against the '
                    'model, winch limits shaded.')
    parser.add_argument('bag', help='bag directory')
    parser.add_argument('-o', '--output', required=True, help='PNG file to write')
    parser.add_argument('--params-file', help='the run\'s params file instead of the bag\'s '
                        'vcable_config')
    parser.add_argument('--namespace', help='namespace of the topics (default: from the bag)')
    parser.add_argument('--title', help='figure title')
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        bag = read_bag(args.bag, namespace=args.namespace)
        config = load_config(bag, args.params_file)
        plot(bag, config, args.output, args.title)
    except (BagError, UsageError) as error:
        print(f'vcable_plot: error: {error}', file=sys.stderr)
        return 2
    except OSError as error:
        print(f'vcable_plot: error: cannot write {args.output}: {error.strerror}',
              file=sys.stderr)
        return 2
    print(f'vcable_plot: wrote {args.output}')
    return 0
