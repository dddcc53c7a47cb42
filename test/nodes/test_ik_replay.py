"""Live replay: the recorded phases of bags/ go into a running ik_node over DDS, and the
setpoints it sends equal the recorded ones (1e-12): a regression guard on model and node."""


import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader
from trajectory_msgs.msg import JointTrajectory

from support.package_files import ROOT
from vcable_ros.bag import reader
from vcable_ros.bag.cdr import decode_trajectory
from vcable_ros.contract import (
    NAMESPACE,
    PHASE,
    SETPOINTS,
)
from vcable_ros.nodes.common import STREAM_QOS
from vcable_ros.nodes.ik import IkNode

BATCH = 50           # phases in flight at once: well inside the depth of 100 of STREAM_QOS


class Replayer(Node):
    def __init__(self, context):
        super().__init__('bag_replayer', namespace=NAMESPACE, context=context)
        self.pub = self.create_publisher(JointTrajectory, PHASE, STREAM_QOS)
        self.received = {topic: [] for topic in SETPOINTS}
        for topic in SETPOINTS:
            self.create_subscription(JointTrajectory, topic,
                                     lambda data, t=topic: self.received[t].append(data),
                                     STREAM_QOS, raw=True)


def _raw_phases(bag):
    with Reader(bag) as r:
        wanted = [c for c in r.connections if c.topic.endswith('/ellipse_phase')]
        return [bytes(d) for _, _, d in r.messages(connections=wanted)]


@pytest.mark.parametrize('name', ['default', 'paper_eq20'])
def test_replayed_phases_give_the_recorded_setpoints(name, session):
    bag = ROOT / 'bags' / name
    recorded = reader.read_bag(bag)
    phase_stamps = set(recorded.trajectories[PHASE].stamp_ns.tolist())
    config = recorded.config['parameters']
    ik = session.add(IkNode(context=session.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in config.items()]))
    replayer = session.add(Replayer(session.context))
    session.spin_until(lambda: replayer.pub.get_subscription_count() >= 1 and all(
        p.get_subscription_count() >= 1 for p in ik.winch_publishers), 10.0,
        'ik_node and the replayer to match')
    phases = _raw_phases(bag)
    for start in range(0, len(phases), BATCH):
        for data in phases[start:start + BATCH]:
            replayer.pub.publish(data)      # the recorded CDR bytes, as recorded
        session.spin_until(lambda: ik.counts['phases'] >= min(start + BATCH, len(phases))
                           and all(len(replayer.received[t]) >= ik.counts['setpoints'] +
                                   ik.counts['holds'] for t in SETPOINTS),
                           10.0, 'the batch to come back')
    for topic in SETPOINTS:
        want = recorded.trajectories[topic]
        keep = np.isin(want.stamp_ns, list(phase_stamps))    # holds are timing, not model
        got = [decode_trajectory(d) for d in replayer.received[topic]]
        got = [g for g in got if g[0] in phase_stamps]
        assert len(got) == keep.sum(), topic
        assert [g[0] for g in got] == want.stamp_ns[keep].tolist(), topic
        for field, column in (('positions', 0), ('velocities', 1), ('accelerations', 2)):
            values = np.array([g[2][0][column] for g in got])
            np.testing.assert_allclose(values, getattr(want, field)[keep], rtol=0, atol=1e-12,
                                       err_msg=f'{topic} {field}')
