"""Section 12: the phase-plane tables a stream builds per (model, limits, period) (no ROS).

What `CurveBounds` builds (curve_bounds._stop_tables, its cache bypassed: the planning
limits, the planning plane and its stop tables per direction), for every preset and
orientation at the default limits and the default stream period; and, reported, a bare
`PhasePlane(model, limits, jerk_max, period)` with both directions of its stop curve, and
the jerk stop curve both ways (cruising, jerk_max at its default) on a plane whose
second-order tables are built.
"""

import time

from vcable_ros.curve_bounds import _stop_tables
from vcable_ros.kinematics import PRESETS, CableModel, Geometry
from vcable_ros.params import Limits, defaults
from vcable_ros.phase_plane import GRID, PhasePlane

from .stats import Runs

ORIENTATIONS = ('tangent', 'rod')


def _timed(fn):
    start = time.perf_counter()
    fn()
    return (time.perf_counter() - start) * 1e3


def bench_tables(runs):
    """{(preset, orientation): {'stream_ms', 'tables_ms', 'jerk_ms': Runs}} and the settings."""
    limits = Limits()
    period = 1.0 / defaults('ik_node')['rate_hz']
    rows = {}
    for preset in PRESETS:
        for orientation in ORIENTATIONS:
            model = CableModel(Geometry.from_preset(preset, orientation=orientation))

            def tables():
                plane = PhasePlane(model, limits, limits.jerk_max, period)
                plane.stop_curve(1)
                plane.stop_curve(-1)
                return plane

            tables()       # warm-up
            stream_ms = Runs(_timed(lambda: _stop_tables(model, limits, period))
                             for _ in range(runs))
            tables_ms = Runs(_timed(tables) for _ in range(runs))
            jerk_ms = []
            for _ in range(runs):
                plane = tables()     # the jerk stop curve on a plane whose tables are built
                jerk_ms.append(_timed(lambda: (plane.jerk_stop_curve(1),
                                               plane.jerk_stop_curve(-1))))
            rows[(preset, orientation)] = {'stream_ms': stream_ms, 'tables_ms': tables_ms,
                                           'jerk_ms': Runs(jerk_ms)}
    return {'rows': rows, 'grid': GRID, 'period': period, 'jerk_max': limits.jerk_max,
            'runs': runs}
