"""Sections 3, 4 (round trip) and 6: the node graph over DDS, between processes.

This process is the publisher and the receiver: a thread publishes
`ellipse_phase` on a fixed schedule, stamping each message with the wall clock
just before `publish()`; a second thread takes `winch_1/setpoint` dry every
RECEIVE_PERIOD with the middleware's receive time of each message (rmw message
info, the system clock, as the recorder takes it), so that receiving costs ~2 µs a
message here and this process is not what loses at high rates (an executor round per
message, ~150-200 µs, was: at 4 kHz it took most of a core).  The node under test
(`ik_node`, or `benchmarks.relay`) runs in its own process and echoes the stamp, so
one hop's latency is receipt time − stamp, on one clock.  The IK node and the relay
run side by side in their own namespaces and their runs alternate, so that
drift of the machine falls on both.  Both ends here deal in CDR bytes
(`vcable_ros.cdr_layout`: phases packed, setpoints taken raw and only their stamp read),
so that this process costs little next to the node it loads.  Each node's CPU time
is its process's utime + stime (every thread, /proc/<pid>/stat) over a run.
"""

import math
import os
import subprocess
import sys
import tempfile
import threading
import time

from . import ROOT
from .core import ALPHA_DOT  # a constant cruise rate, inside every winch limit
from .stats import cpu_seconds

# How often the harness takes its setpoint queues (s): latency is the middleware's
# receive time, so this only bounds how soon a run sees its last message.
RECEIVE_PERIOD = 0.002

# ik_node's stream timing for the harness, whose phases pause between runs (while the other
# node's run goes on, up to a ladder run): no stop in a pause (input_timeout), and a phase
# is served up to 1 s late (max_phase_age) before it is refused as a backlog.  No winch
# driver here: the first point is the model's (require_measured off; on, nothing is sent).
# ik_node is the managed node as deployed: it autostarts, configure then activate.
IK_TIMING = ('-p', 'lookahead:=10.0', '-p', 'input_timeout:=9.5', '-p', 'max_phase_age:=1.0',
             '-p', 'fault_rejoin:=auto', '-p', 'require_measured:=false')

NODE_COMMANDS = {
    'ik': 'import sys; from vcable_ros.nodes.ik import main; sys.exit(main())',
    'relay': 'import sys; from benchmarks.relay import main; sys.exit(main())',
    'relay_events': 'import sys; from benchmarks.relay import main_events as m; sys.exit(m())',
    'trajectory': 'import sys; from vcable_ros.nodes.trajectory import main; sys.exit(main())',
    'winch_sim': 'import sys; from vcable_ros.nodes.winch_sim import main; sys.exit(main())',
    'mobility': 'import sys; from vcable_ros.nodes.mobility import main; sys.exit(main())',
}


def start_node(kind, namespace, env, ros_args=()):
    """The node's process; its stderr goes to a temporary file (`process.log`), not a pipe
    nobody drains, which a chatty node would fill and block on."""
    return spawn([sys.executable, '-c', NODE_COMMANDS[kind], '--ros-args', '-r',
                  f'__ns:={namespace}', '--log-level', 'warn', *ros_args], env)


def spawn(command, env):
    """A process of `command` in the repository root, stderr to `process.log` (start_node)."""
    log = tempfile.TemporaryFile('w+', encoding='utf-8', errors='replace')
    try:
        process = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                                   stderr=log, text=True)
    except BaseException:
        log.close()
        raise
    process.log = log
    return process


def stderr_tail(process, lines=20):
    """The last `lines` lines the node wrote to stderr so far."""
    log = process.log
    if log.closed:
        return ''
    log.flush()
    log.seek(0)
    return ''.join(log.readlines()[-lines:])


def stop_nodes(processes, timeout=10.0):
    """SIGINT to every process at once, as a user would, so their shutdowns overlap; their
    exit codes in order (main_for exits 0 on SIGINT).  One still running `timeout` s after
    the signal is killed."""
    running = [p for p in processes if p.poll() is None]
    for process in running:
        process.send_signal(2)
    deadline = time.monotonic() + timeout
    for process in running:
        try:
            process.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    for process in processes:
        process.log.close()
    return [process.returncode for process in processes]


def stop_node(process, timeout=10.0):
    """stop_nodes of one process: its exit code."""
    return stop_nodes([process], timeout)[0]


class Harness:
    """One rclpy node in this process: phase publishers and setpoint receivers per namespace."""

    def __init__(self, namespaces):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from trajectory_msgs.msg import JointTrajectory

        from vcable_ros.contract import DIAGNOSTICS, PHASE, WINCH_SETPOINTS
        from vcable_ros.nodes.common import STREAM_QOS

        self._rclpy = rclpy
        rclpy.init()
        self.node = Node('bench_harness')
        self._receiver = Node('bench_receiver')
        self._closed = threading.Event()
        self.pubs, self.subs, self.received = {}, {}, {}
        for ns in namespaces:
            self.pubs[ns] = self.node.create_publisher(JointTrajectory, f'{ns}/{PHASE}',
                                                       STREAM_QOS)
            self.received[ns] = []
            # The callback never runs: the receiver node is in no executor; _receive takes.
            self.subs[ns] = self._receiver.create_subscription(
                JointTrajectory, f'{ns}/{WINCH_SETPOINTS[0]}', lambda data: None, STREAM_QOS,
                raw=True)
        self.diagnostics = []     # (status name, message, {key: value}, watched CPU s, at s)
        self._watched_pid = None
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics, 50)
        # The phase is one motion at the cruise rate on the wall clock, whatever the pauses
        # between runs: the IK node's continuity guard sees no jump.
        self._origin_ns = time.time_ns()
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        self._receive_thread = threading.Thread(target=self._receive, daemon=True)
        self._receive_thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:   # shutdown while spinning
            pass

    def _receive(self):
        """Every RECEIVE_PERIOD, each setpoint queue taken dry: (receive time, stamp) in ns."""
        from vcable_ros.cdr_layout import stamp_of
        from vcable_ros.nodes.wire import take_queue

        while not self._closed.wait(RECEIVE_PERIOD):
            for ns, subscription in self.subs.items():
                for data, info in take_queue(subscription):
                    sec, nanosec = stamp_of(data)
                    self.received[ns].append((info['received_timestamp'],
                                              sec * 1_000_000_000 + nanosec))

    def _on_diagnostics(self, msg):
        cpu = cpu_seconds(self._watched_pid) if self._watched_pid else None
        now = time.perf_counter()
        for status in msg.status:
            self.diagnostics.append((status.name, status.message,
                                     {kv.key: kv.value for kv in status.values}, cpu, now))

    def watch_cpu(self, pid):
        """Read this process's CPU time at each /diagnostics message, the moment it arrives."""
        self._watched_pid = pid

    def wait_matched(self, ns, timeout=20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if (self.pubs[ns].get_subscription_count() >= 1
                    and self.subs[ns].get_publisher_count() >= 1):
                return True
            time.sleep(0.05)
        return False

    def run(self, ns, rate_hz, duration, drain=1.0):
        """Publish phases to `ns` at rate_hz for `duration` s; latencies (µs) and counts."""
        from vcable_ros.nodes.wire import PHASE_LAYOUT

        n = max(1, int(round(rate_hz * duration)))
        period = 1.0 / rate_hz
        pub, pack, origin = self.pubs[ns], PHASE_LAYOUT.pack, self._origin_ns
        rate, rest = (ALPHA_DOT,), (0.0,)
        received = self.received[ns] = []
        sent = []
        start = time.perf_counter()
        for k in range(n):
            delay = start + k * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            stamp = time.time_ns()
            pub.publish(pack(*divmod(stamp, 1_000_000_000),
                             (ALPHA_DOT * (stamp - origin) * 1e-9,), rate, rest))
            sent.append(stamp)
        elapsed = time.perf_counter() - start
        deadline = time.monotonic() + drain
        wanted = set(sent)
        while time.monotonic() < deadline:
            if sum(1 for _, s in received if s in wanted) >= n:
                break
            time.sleep(0.02)
        got = {}
        for recv, stamp in list(received):
            if stamp in wanted and stamp not in got:
                got[stamp] = (recv - stamp) / 1e3
        latencies = sorted(got.values())
        return {'sent': n, 'received': len(got), 'lost': n - len(got),
                'achieved_hz': n / elapsed if elapsed > 0 else float('inf'),
                'latencies_us': latencies}

    def call_service(self, srv_type, name, calls, timeout=10.0):
        """Round trips (ms) of `calls` calls to a service, one at a time."""
        client = self.node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError(f'service {name} did not appear within {timeout} s')
        times, last = [], None
        for _ in range(calls):
            done = threading.Event()
            start = time.perf_counter()
            future = client.call_async(srv_type.Request())
            future.add_done_callback(lambda _f: done.set())
            if not done.wait(timeout):
                raise RuntimeError(f'service {name} did not answer within {timeout} s')
            times.append((time.perf_counter() - start) * 1e3)
            last = future.result()
        self.node.destroy_client(client)
        return times, last

    def close(self):
        self._closed.set()
        self._receive_thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self._receiver.destroy_node()
        self._rclpy.try_shutdown()
        self._thread.join(5.0)


def bench_env(domain_id):
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, (str(ROOT), env.get('PYTHONPATH'))))
    return env


def _summary(result):
    from .stats import percentile
    lat = result['latencies_us']
    return {'p50': percentile(lat, 50), 'p99': percentile(lat, 99),
            'max': lat[-1] if lat else float('nan'), 'lost': result['lost'],
            'sent': result['sent'], 'received': result['received'],
            'achieved_hz': result['achieved_hz']}


# Unmeasured phases before each run (s): the runs of the other nodes pause this node's
# input for up to ~9 s, near ik_node's input_timeout (9.5 s, below its largest lookahead);
# a watchdog stop there would leave the phases of its ~0.2 s unserved in the run.
WARM_UP = 0.3


def _measured_run(harness, kind, pid, rate, seconds):
    """One run's summary plus the node's CPU time over it, per phase it served, after
    WARM_UP s of the same phases unmeasured."""
    harness.run(f'/bench_{kind}', rate, WARM_UP, drain=WARM_UP)
    before = cpu_seconds(pid)
    s = _summary(harness.run(f'/bench_{kind}', rate, seconds))
    s['cpu_s'] = cpu_seconds(pid) - before
    s['cpu_per_phase_us'] = s['cpu_s'] / s['received'] * 1e6 if s['received'] else math.nan
    return s


def bench_pipeline(env, runs, latency_plan, ladder, ladder_seconds, mobility_calls,
                   graph_plan, log):
    """Sections 3, 4 (round trip) and 6.  latency_plan: {rate_hz: seconds per run};
    graph_plan: {rate_hz: seconds measured}."""
    from std_srvs.srv import Trigger

    from .stats import Runs, vm_hwm_kib

    # relay: the naive rclpy relay, the targets' baseline; relay_events: the same relay on
    # this package's executor, for what the IK itself costs (latency runs only).
    kinds = ('ik', 'relay', 'relay_events')
    ladder_kinds = ('ik', 'relay')
    procs = {kind: start_node(kind, f'/bench_{kind}', env, IK_TIMING if kind == 'ik' else ())
             for kind in kinds}
    procs['mobility'] = start_node('mobility', '/bench_mob', env)
    harness = Harness([f'/bench_{k}' for k in kinds])
    out = {'latency': {}, 'ladder': {k: [] for k in ladder_kinds}, 'memory_kib': {}, 'exit': {},
           'graph': {}}
    try:
        for kind in kinds:
            if not harness.wait_matched(f'/bench_{kind}'):
                state = ('running' if procs[kind].poll() is None
                         else f'exit {procs[kind].returncode}')
                raise RuntimeError(f'{kind}: no match on DDS within 20 s ({state}); its '
                                   f'stderr ends:\n{stderr_tail(procs[kind])}')
            harness.run(f'/bench_{kind}', 1000, 1.0)      # warm-up, discarded
        for rate, seconds in latency_plan.items():
            per = {k: [] for k in kinds}
            for i in range(runs):
                for kind in (kinds if i % 2 == 0 else kinds[::-1]):
                    per[kind].append(_measured_run(harness, kind, procs[kind].pid, rate,
                                                   seconds))
            out['latency'][rate] = {
                kind: {key: Runs(r[key] for r in rs)
                       for key in ('p50', 'p99', 'max', 'lost', 'cpu_per_phase_us')}
                | {'seconds': seconds, 'runs': rs,
                   # All runs' CPU over all their phases: more clock ticks than one run.
                   'cpu_per_phase_all_us': sum(r['cpu_s'] for r in rs) /
                   max(1, sum(r['received'] for r in rs)) * 1e6}
                for kind, rs in per.items()}
            log(f'latency {rate} Hz: ' + ', '.join(
                f'{k} p50 {out["latency"][rate][k]["p50"].median:.0f} us, CPU '
                f'{out["latency"][rate][k]["cpu_per_phase_all_us"]:.0f} us/phase'
                for k in kinds))
        passing = dict.fromkeys(ladder_kinds, True)
        for rate in ladder:
            for kind in ladder_kinds:
                if not passing[kind]:
                    continue
                s = _measured_run(harness, kind, procs[kind].pid, rate, ladder_seconds)
                s['rate_hz'] = rate
                s['zero_loss'] = s['lost'] == 0 and s['achieved_hz'] >= 0.97 * rate
                out['ladder'][kind].append(s)
                passing[kind] = s['zero_loss']
            log(f'ladder {rate} Hz: ' + ', '.join(
                f'{k} lost {out["ladder"][k][-1]["lost"]}' for k in ladder_kinds
                if out['ladder'][k] and out['ladder'][k][-1]['rate_hz'] == rate))
            if not any(passing.values()):
                break
        times, response = harness.call_service(Trigger, '/bench_mob/check_mobility',
                                               mobility_calls)
        out['mobility_rtt_ms'] = Runs(times)
        out['mobility_success'] = bool(response.success)
        for kind, proc in procs.items():
            out['memory_kib'][f'{kind}_node' if kind != 'relay' else 'relay_node'] = \
                vm_hwm_kib(proc.pid)
        out['exit'].update(zip(procs, stop_nodes(list(procs.values()))))
        # Section 6: the graph's three nodes, each in its own process.
        for rate, seconds in graph_plan.items():
            out['graph'][rate] = bench_graph(harness, env, rate, seconds, out['exit'])
            out['memory_kib'].update(out['graph'][rate].pop('memory_kib'))   # the last rate's
            log(f'graph {rate} Hz: total CPU {out["graph"][rate]["total_cpu"]:.1%} of a core, '
                f'trajectory_node {out["graph"][rate]["phases_per_cpu_s"]:.0f} phases/CPU-s')
    finally:
        harness.close()
        left = [kind for kind in procs if kind not in out['exit']]
        out['exit'].update(zip(left, stop_nodes([procs[kind] for kind in left])))
    return out


TRAJECTORY_STATUS = 'trajectory_node: phase'


def bench_graph(harness, env, rate, seconds, exits, timeout=30.0):
    """The node graph as deployed, each node in its own process: trajectory_node at `rate`
    -> ik_node (stream period 1/rate) -> winch_sim_node 1 and 2 (states at `rate`; the IK
    node waits for both winches' states before it is ready).  Measured over `seconds` once
    the motion runs: each process's CPU as a share of one core, and trajectory_node's
    phases per CPU-second (its `published` count on /diagnostics against its CPU time
    read as each report arrives)."""
    from .stats import vm_hwm_kib

    ns = f'/bench_graph_{int(rate)}'
    rate_arg = ('-p', f'rate_hz:={float(rate)}')
    graph = {
        'ik_node (graph)': start_node('ik', ns, env, rate_arg),
        **{f'winch_sim_node {i}': start_node('winch_sim', ns, env, ('-p', f'winch:={i}',
                                                                   *rate_arg))
           for i in (1, 2)},
        'trajectory_node': start_node('trajectory', ns, env, (*rate_arg, '-p', 'cycles:=0')),
    }
    harness.watch_cpu(graph['trajectory_node'].pid)
    harness.diagnostics.clear()

    def reports():
        return [(int(values['published']), cpu, at)
                for name, message, values, cpu, at in list(harness.diagnostics)
                if name == TRAJECTORY_STATUS and message == 'running' and cpu is not None]

    try:
        deadline = time.monotonic() + timeout
        while len(reports()) < 1:
            if time.monotonic() > deadline or any(p.poll() is not None for p in graph.values()):
                raise RuntimeError(f'graph at {rate} Hz: the motion did not start; '
                                   f'trajectory_node stderr ends:\n'
                                   f'{stderr_tail(graph["trajectory_node"])}')
            time.sleep(0.05)
        first = reports()[-1]
        cpu0 = {name: cpu_seconds(p.pid) for name, p in graph.items()}
        wall0 = time.perf_counter()
        time.sleep(seconds)
        cpu1 = {name: cpu_seconds(p.pid) for name, p in graph.items()}
        wall = time.perf_counter() - wall0
        last = reports()[-1]
        share = {name: (cpu1[name] - cpu0[name]) / wall for name in graph}
        memory = {name: vm_hwm_kib(proc.pid) for name, proc in graph.items()}
    finally:
        harness.watch_cpu(None)
        exits.update(zip((f'{name} {rate:g} Hz' for name in graph),
                         stop_nodes(list(graph.values()))))
    phases, cpu, span = last[0] - first[0], last[1] - first[1], last[2] - first[2]
    return {'seconds': wall, 'cpu_share': share, 'total_cpu': sum(share.values()),
            'phases': phases, 'phases_per_cpu_s': phases / cpu if cpu > 0 else math.nan,
            'published_hz': phases / span if span > 0 else math.nan, 'memory_kib': memory}
