"""mobility_node: the check_mobility service over the rigid 2RPR-PRRP mechanism."""

import json
import math

from diagnostic_msgs.msg import DiagnosticStatus
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from .. import params
from ..contract import CHECK_MOBILITY, PHASE
from ..mechanism import MechanismError, analyse, load_mechanism
from ..paper_mechanisms import hybrid
from .common import STREAM_QOS, SchemaParameters, VcableNode, main_for, phase_of


class MobilityNode(VcableNode):
    NODE_NAME = 'mobility_node'

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.phase = None
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure)
        self.create_subscription(JointTrajectory, PHASE, self._on_phase, STREAM_QOS)
        self.create_service(Trigger, CHECK_MOBILITY, self._check_mobility)

    def _configure(self, values):
        # docs/design/interfaces.md: the rigid mechanism, platform rigid with the trammel rod.
        self._geometry = params.geometry_from(values).with_orientation('rod')
        self._expected_dof = values['expected_dof']
        self._start_phase = values['start_phase']

    def _on_phase(self, msg):
        try:
            alpha = phase_of(msg)[0]
        except ValueError:
            return   # the IK node reports malformed phases; here they only cannot move the pose
        if math.isfinite(alpha):
            self.phase = alpha

    def analysis(self):
        """The mobility report at the latest phase (the start phase before any has arrived);
        for a geometry the engine cannot build (an attachment on its anchor, say), a report
        holding only `error` and `phase`."""
        alpha = self._start_phase if self.phase is None else self.phase
        try:
            report = analyse(load_mechanism(hybrid(self._geometry, alpha)))
        except MechanismError as error:
            report = {'error': str(error)}
        report['phase'] = alpha
        return report

    def _check_mobility(self, request, response):
        report = self.analysis()
        response.success = report.get('dof') == self._expected_dof
        response.message = json.dumps(report)
        self._publish_report(report)
        return response

    def report(self):
        self._publish_report(self.analysis())

    def _publish_report(self, report):
        if 'error' in report:
            self.publish_diagnostics('mobility', DiagnosticStatus.ERROR,
                                     f'cannot analyse: {report["error"]}',
                                     {'phase': report['phase']})
            return
        level = (DiagnosticStatus.OK if report['dof'] == self._expected_dof and
                 not report['singular'] else DiagnosticStatus.ERROR)
        singular = report['singular_values']
        self.publish_diagnostics(
            'mobility', level, f'{report["dof"]} DoF ({report["motion"]})',
            {'dof': report['dof'], 'expected_dof': self._expected_dof, 'motion': report['motion'],
             'gk_modified': report['gk_modified'], 'gk_classic': report['gk_classic'],
             'phase': report['phase'], 'singular': report['singular'],
             'smallest_kept_sv': singular['smallest_kept'],
             'largest_dropped_sv': singular['largest_dropped']})


def main(args=None):
    return main_for(MobilityNode, args)
