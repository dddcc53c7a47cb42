"""trajectory_node over DDS: a new profile restarts the motion, other changes do not."""

from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from support.ros import Probe
from vcable_ros.nodes.trajectory import TrajectoryNode


def from_start(msg):
    duration = msg.points[0].time_from_start
    return duration.sec + duration.nanosec * 1e-9


def test_rate_change_keeps_the_motion_a_profile_change_restarts_it(session):
    trajectory = session.add(TrajectoryNode(context=session.context, parameter_overrides=[
        Parameter('start_delay', value=0.0), Parameter('cycles', value=0),
        Parameter('wait_for_ready', value=False)]))
    probe = session.add(Probe(session.context))
    client = AsyncParameterClient(probe, 'trajectory_node')
    session.spin_until(lambda: len(probe.phases) >= 20 and client.services_are_ready(),
                       what='the motion to run')

    def change(**values):
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        session.spin_until(future.done, what=f'set {values}')
        assert all(r.successful for r in future.result().results)
        count = len(probe.phases)
        session.spin_until(lambda: len(probe.phases) >= count + 20, what='more phases')
        return [from_start(m) for m in probe.phases[count:]]

    before = from_start(probe.phases[-1])
    after_rate = change(rate_hz=200.0)
    assert after_rate[0] > before          # the same motion, going on
    after_profile = change(period=10.0)
    # Restarted: the first phase of the new motion is its start, t = 0 exactly (however long
    # the machine took to deliver the 20 phases).
    assert 0.0 in after_profile
    assert trajectory.parameters.values['period'] == 10.0
