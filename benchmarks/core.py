"""Sections 1 and 2: the kinematic core, batch and per tick (no ROS)."""

import gc
import math
import time
import tracemalloc

import numpy as np

from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.params import Limits

from .stats import Runs

ALPHA_DOT = 2.0 * math.pi / 20.0     # one cycle in 20 s, the paper's cruise rate


def inputs(n, seed=6):
    """(α, α̇, α̈) arrays of n samples: phases over many cycles, rates and accelerations
    of the smooth profile's order of magnitude (all inside the winch limits)."""
    rng = np.random.default_rng(seed)
    alpha = rng.uniform(0.0, 2.0 * math.pi, n)
    alpha_dot = ALPHA_DOT * rng.uniform(0.0, 1.0, n)
    alpha_ddot = rng.uniform(-0.2, 0.2, n)
    return alpha, alpha_dot, alpha_ddot


def _timed(fn, min_time):
    """Seconds per call of fn, calling it until min_time has passed (at least once)."""
    calls, start = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time:
            return elapsed / calls


def loop(model, alpha, alpha_dot, alpha_ddot):
    """The honest baseline: a plain Python loop over the samples, one `sample()` each."""
    sample = model.sample
    n = len(alpha)
    lengths, speeds, accels = [None] * n, [None] * n, [None] * n
    for i in range(n):
        l1, l2, v1, v2, a1, a2 = sample(alpha[i], alpha_dot[i], alpha_ddot[i])
        lengths[i], speeds[i], accels[i] = (l1, l2), (v1, v2), (a1, a2)
    return lengths, speeds, accels


def bench_batch(sizes, runs, loop_n, min_time):
    model = CableModel(Geometry())
    rows = []
    for n in sizes:
        a, ad, add = inputs(n)
        model.batch(a, ad, add)                       # warm-up
        rates = Runs(n / _timed(lambda: model.batch(a, ad, add), min_time) for _ in range(runs))
        gc.collect()
        tracemalloc.start()
        base = tracemalloc.get_traced_memory()[0]
        result = model.batch(a, ad, add)
        peak = tracemalloc.get_traced_memory()[1] - base
        tracemalloc.stop()
        output = sum(r.nbytes for r in result)
        del result
        rows.append({'n': n, 'rate': rates, 'peak_bytes': peak,
                     'peak_per_sample': peak / n, 'output_per_sample': output / n,
                     'input_per_sample': 3 * 8})
        del a, ad, add
    a, ad, add = (v.tolist() for v in inputs(loop_n))
    loop_rates = Runs(loop_n / _timed(lambda: loop(model, a, ad, add), min_time)
                      for _ in range(runs))
    # The same numbers both ways (the loop is the baseline only if it computes what batch does).
    check = np.asarray(loop(model, a[:1000], ad[:1000], add[:1000]))
    batch = np.asarray(model.batch(np.array(a[:1000]), np.array(ad[:1000]), np.array(add[:1000])))
    agree = float(np.max(np.abs(check - batch)))
    return {'rows': rows, 'loop_rate': loop_rates, 'loop_n': loop_n, 'agree': agree}


def bench_tick(runs, ticks):
    """One tick as ik_node does it: sample() for both cables, then the limit check."""
    model = CableModel(Geometry())
    limits = Limits()
    a, ad, add = (v.tolist() for v in inputs(ticks, seed=7))
    sample, within = model.sample, limits.within

    def ticks_loop():
        for i in range(ticks):
            l1, l2, v1, v2, a1, a2 = sample(a[i], ad[i], add[i])
            if not (within(l1, v1, a1) and within(l2, v2, a2)):
                raise AssertionError('benchmark inputs must be inside the limits')

    def sample_loop():
        for i in range(ticks):
            sample(a[i], ad[i], add[i])

    def empty_loop():
        for i in range(ticks):
            a[i], ad[i], add[i]

    return {'tick_us': Runs(_timed(ticks_loop, 0.0) / ticks * 1e6 for _ in range(runs)),
            'sample_us': Runs(_timed(sample_loop, 0.0) / ticks * 1e6 for _ in range(runs)),
            'loop_us': Runs(_timed(empty_loop, 0.0) / ticks * 1e6 for _ in range(runs)),
            'ticks': ticks}
