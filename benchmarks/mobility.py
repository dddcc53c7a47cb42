"""Section 4 (engine part): the mobility engine on the hybrid mechanism and on 6-UPS."""

import time

from vcable_ros.kinematics import Geometry
from vcable_ros.mechanism import analyse, load_mechanism
from vcable_ros.paper_mechanisms import DEFAULT_PHASE, hybrid

from . import ROOT
from .stats import Runs

CASES = {
    # What mobility_node analyses on each check_mobility: the rigid hybrid at a phase.
    'hybrid 2RPR-PRRP': lambda: hybrid(Geometry().with_orientation('rod'), DEFAULT_PHASE),
    '6-UPS': lambda: ROOT / 'config' / 'mechanisms' / '6ups.yaml',
}


def bench_engine(runs, calls):
    """Per case: load (file/dict → Mechanism) and analyse times in ms, median of `runs`
    runs, each the mean of `calls` calls."""
    out = {}
    for name, source in CASES.items():
        mechanism = load_mechanism(source())
        report = analyse(mechanism)
        loads, engines = [], []
        for _ in range(runs):
            start = time.perf_counter()
            for _ in range(calls):
                load_mechanism(source())
            loads.append((time.perf_counter() - start) / calls * 1e3)
            start = time.perf_counter()
            for _ in range(calls):
                analyse(mechanism)
            engines.append((time.perf_counter() - start) / calls * 1e3)
        out[name] = {'load_ms': Runs(loads), 'engine_ms': Runs(engines), 'dof': report['dof'],
                     'motion': report['motion']}
    return out
