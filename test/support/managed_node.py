"""A small managed node for the tests of nodes.common.ManagedVcableNode (test-only).

It declares ik_node's parameters (unloaded until configure, as ik_node's are), builds a
`model` in configure, counts on a timer at PERIOD and tries to send each count through a
lifecycle publisher in every state, and streams a stop of STOP_POINTS points with `paced`
in deactivate (rest() finishes it).  A test makes any hook refuse or raise on purpose, or
the stop break midway.
"""

from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import String

from vcable_ros import params
from vcable_ros.nodes.common import STREAM_QOS, ManagedVcableNode, Refused, SchemaParameters

OUTPUT = 'demo/output'
PERIOD = 0.01      # s
STOP_POINTS = 5


class ManagedDemoNode(ManagedVcableNode):
    NODE_NAME = 'managed_demo'

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.refuse = set()     # hooks that raise Refused
        self.fail = set()       # hooks that raise RuntimeError
        self.break_stop_after = None   # deactivate raises after this many stop points
        self._stop_sent = 0     # points of the current stop sent
        self.calls = []         # hooks run, in order
        self.model = None
        self.attempts = 0       # counts sent to the publisher, delivered or not
        # `attempts` at each activate hook: the publisher is enabled only after the hook
        # returns, so a count delivered from that activation on is at least this.
        self.activated_at = []
        self.stop_times = []    # node-clock ns of each stop point
        self.output = self.create_lifecycle_publisher(String, OUTPUT, STREAM_QOS)
        self.applied = []       # the values of each load and accepted change
        self.parameters = SchemaParameters(self, 'ik_node', self.applied.append, load=False)
        self.create_timer(PERIOD, self._tick)

    def _hook(self, name):
        self.calls.append(name)
        if name in self.refuse:
            raise Refused(f'{name} refused on purpose')
        if name in self.fail:
            raise RuntimeError(f'{name} broke on purpose')

    def configure(self):
        self.model = 'built'      # before the checks: a refusal must release it
        try:
            self.parameters.load()
        except params.ParameterError as error:
            raise Refused(error) from None
        self._hook('configure')

    def activate(self):
        self.activated_at.append(self.attempts)
        self._hook('activate')
        self._stop_sent = 0

    def deactivate(self):
        self._hook('deactivate')
        self._stop(self.break_stop_after)

    def rest(self):
        self.calls.append('rest')
        self._stop()

    def _stop(self, break_after=None):
        """The stop's points from where it is, one a PERIOD."""
        for now_ns in self.paced(PERIOD, limit=1.0):
            if self._stop_sent == STOP_POINTS:
                return
            if self._stop_sent == break_after:
                raise RuntimeError('the stop broke midway on purpose')
            self.stop_times.append(now_ns)
            self.output.publish(String(data=f'stop {self._stop_sent}'))
            self._stop_sent += 1

    def release(self):
        self.calls.append('release')
        self.parameters.unload()
        self.model = None

    def _tick(self):
        if self.model is not None:
            self.output.publish(String(data=f'tick {self.attempts}'))
            self.attempts += 1

    def report(self):
        self.publish_diagnostics('demo', DiagnosticStatus.OK, 'ok', {'attempts': self.attempts})
