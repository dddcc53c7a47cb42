"""Sections 3, 4 (round trip) and 6: the node graph over DDS, between processes.

This process is the publisher and the receiver: a thread publishes
`ellipse_phase` on a fixed schedule, stamping each message with the wall clock
just before `publish()`; an executor thread receives `winch_1/setpoint` and
takes the wall clock at the callback's entry.  The node under test (`ik_node`,
or `benchmarks.relay`) runs in its own process and echoes the stamp, so one
hop's latency is receipt time − stamp, on one clock.  The IK node and the relay
run side by side in their own namespaces and their runs alternate, so that
drift of the machine falls on both.
"""

import os
import subprocess
import sys
import tempfile
import threading
import time

from . import ROOT
from .core import ALPHA_DOT  # a constant cruise rate, inside every winch limit

NODE_COMMANDS = {
    'ik': 'import sys; from vcable_ros.nodes.ik import main; sys.exit(main())',
    'relay': 'import sys; from benchmarks.relay import main; sys.exit(main())',
    'trajectory': 'import sys; from vcable_ros.nodes.trajectory import main; sys.exit(main())',
    'winch_sim': 'import sys; from vcable_ros.nodes.winch_sim import main; sys.exit(main())',
    'mobility': 'import sys; from vcable_ros.nodes.mobility import main; sys.exit(main())',
}


def start_node(kind, namespace, env, ros_args=()):
    """The node's process; its stderr goes to a temporary file (`process.log`), not a pipe
    nobody drains, which a chatty node would fill and block on."""
    command = [sys.executable, '-c', NODE_COMMANDS[kind], '--ros-args', '-r',
               f'__ns:={namespace}', '--log-level', 'warn', *ros_args]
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


def stop_node(process, timeout=10.0):
    """SIGINT, as a user would; the exit code (main_for exits 0 on SIGINT)."""
    if process.poll() is None:
        process.send_signal(2)
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    process.log.close()
    return process.returncode


class Harness:
    """One rclpy node in this process: phase publishers and setpoint receivers per namespace."""

    def __init__(self, namespaces):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from trajectory_msgs.msg import JointTrajectory

        from vcable_ros.contract import PHASE, WINCH_SETPOINTS
        from vcable_ros.nodes.common import STREAM_QOS

        self._rclpy = rclpy
        rclpy.init()
        self.node = Node('bench_harness')
        self.pubs, self.subs, self.received = {}, {}, {}
        for ns in namespaces:
            self.pubs[ns] = self.node.create_publisher(JointTrajectory, f'{ns}/{PHASE}',
                                                       STREAM_QOS)
            self.received[ns] = []
            self.subs[ns] = self.node.create_subscription(
                JointTrajectory, f'{ns}/{WINCH_SETPOINTS[0]}',
                lambda msg, ns=ns: self._on_setpoint(ns, msg), STREAM_QOS)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:   # shutdown while spinning
            pass

    def _on_setpoint(self, ns, msg):
        now = time.time_ns()
        stamp = msg.header.stamp
        self.received[ns].append((now, stamp.sec * 1_000_000_000 + stamp.nanosec))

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
        from builtin_interfaces.msg import Time

        from vcable_ros.contract import PHASE_JOINT
        from vcable_ros.nodes.common import trajectory_msg

        n = max(1, int(round(rate_hz * duration)))
        period = 1.0 / rate_hz
        messages = [trajectory_msg(Time(), [PHASE_JOINT], [ALPHA_DOT * k * period],
                                   [ALPHA_DOT], [0.0]) for k in range(n)]
        pub = self.pubs[ns]
        received = self.received[ns] = []
        sent = []
        start = time.perf_counter()
        for k, msg in enumerate(messages):
            delay = start + k * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            stamp = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            pub.publish(msg)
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
        self.executor.shutdown()
        self.node.destroy_node()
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
            'sent': result['sent'], 'achieved_hz': result['achieved_hz']}


def bench_pipeline(env, runs, latency_plan, ladder, ladder_seconds, mobility_calls,
                   graph_seconds, log):
    """Sections 3, 4 (round trip) and 6.  latency_plan: {rate_hz: seconds per run}."""
    from std_srvs.srv import Trigger

    from .stats import Runs, vm_hwm_kib

    kinds = ('ik', 'relay')
    procs = {kind: start_node(kind, f'/bench_{kind}', env) for kind in kinds}
    procs['mobility'] = start_node('mobility', '/bench_mob', env)
    harness = Harness([f'/bench_{k}' for k in kinds])
    out = {'latency': {}, 'ladder': {k: [] for k in kinds}, 'memory_kib': {}, 'exit': {}}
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
                    per[kind].append(_summary(harness.run(f'/bench_{kind}', rate, seconds)))
            out['latency'][rate] = {
                kind: {key: Runs(r[key] for r in rs) for key in ('p50', 'p99', 'max', 'lost')}
                | {'seconds': seconds, 'runs': rs} for kind, rs in per.items()}
            log(f'latency {rate} Hz: ' + ', '.join(
                f'{k} p50 {out["latency"][rate][k]["p50"].median:.0f} us' for k in kinds))
        passing = dict.fromkeys(kinds, True)
        for rate in ladder:
            for kind in kinds:
                if not passing[kind]:
                    continue
                s = _summary(harness.run(f'/bench_{kind}', rate, ladder_seconds))
                s['rate_hz'] = rate
                s['zero_loss'] = s['lost'] == 0 and s['achieved_hz'] >= 0.97 * rate
                out['ladder'][kind].append(s)
                passing[kind] = s['zero_loss']
            log(f'ladder {rate} Hz: ' + ', '.join(
                f'{k} lost {out["ladder"][k][-1]["lost"]}' for k in kinds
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
    finally:
        harness.close()
        for kind, proc in procs.items():
            out['exit'][kind] = stop_node(proc)
    # Section 6: the graph's other nodes, each in its own process, at 1 kHz.
    graph = {
        'ik_node (graph)': start_node('ik', '/bench_graph', env),
        'winch_sim_node': start_node('winch_sim', '/bench_graph', env,
                                     ('-p', 'winch:=1', '-p', 'rate_hz:=1000.0')),
        'trajectory_node': start_node('trajectory', '/bench_graph', env,
                                      ('-p', 'rate_hz:=1000.0', '-p', 'cycles:=0')),
    }
    try:
        time.sleep(graph_seconds)
        for name, proc in graph.items():
            out['memory_kib'][name] = vm_hwm_kib(proc.pid)
    finally:
        for name, proc in graph.items():
            out['exit'][name] = stop_node(proc)
    return out
