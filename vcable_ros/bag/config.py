"""The configuration a bag is checked and drawn with: its vcable_config, or a params file."""

import math

from .. import params
from ..dynamics import TensionModel
from ..kinematics import CableModel, Geometry, GeometryError
from .errors import UsageError


class Config:
    """What the validator needs: model, limits, input timeout and the tension model, and
    where they came from."""

    def __init__(self, values, geometry, source):
        self.values = values
        self.geometry = geometry
        self.model = CableModel(geometry)
        # A bag recorded before jerk_max existed was sent without a jerk limit.
        self.limits = params.limits_from({'jerk_max': math.inf, **values})
        # Why the jerk check cannot judge the bag (None: it can): no limit to judge by.
        self.jerk_unchecked = (None if math.isfinite(self.limits.jerk_max)
                               else 'jerk_max is inf' if 'jerk_max' in values
                               else 'the bag has no jerk_max (give --jerk-max)')
        self.timeout = float(values['input_timeout'])
        # The timing contract: each setpoint is the model at stamp + lookahead (0 for a bag
        # recorded before it, when a setpoint was the model at its phase's stamp).
        self.lookahead = float(values.get('lookahead', 0.0))
        self.source = source
        # How the stream rejoins after each cause of a stop, and how far from a pose the
        # first point may start (a bag recorded before them: one `rejoin` for both, 1e-6 m).
        defaults = params.defaults('ik_node')
        legacy = values.get('rejoin')
        self.rejoin = {cause: values.get(f'{cause}_rejoin', legacy or defaults[f'{cause}_rejoin'])
                       for cause in ('fault', 'stall')}
        self.rejoin['request'] = 'manual'     # after deactivate, only an activate rejoins
        self.pose_tolerance = float(values.get('pose_tolerance', 1e-6))
        self.period = 1.0 / float(values.get('rate_hz', params.defaults('ik_node')['rate_hz']))
        # A bag recorded before the tension parameters existed: their defaults.
        self.tensions = TensionModel(geometry, params.dynamics_from(
            {**params.defaults('ik_node'), **values}))


def load_config(bag, params_file=None):
    if params_file is not None:
        try:
            values = params.load_params_file(params_file, 'ik_node')
        except params.ParameterError as error:
            raise UsageError(str(error)) from None
        return Config(values, params.geometry_from(values), f'params file {params_file}')
    if bag.config is None:
        raise UsageError(f'{bag.path}: no vcable_config message in the bag; give the run\'s '
                         f'configuration with --params-file')
    try:
        values = params.values_from_json(bag.config['parameters'])
        geometry = Geometry.from_dict(bag.config['geometry'])
        return Config(values, geometry, f'vcable_config of {bag.config.get("node", "?")}')
    except (KeyError, TypeError, ValueError, GeometryError, params.ParameterError) as error:
        raise UsageError(f'{bag.path}: the bag\'s vcable_config is unusable ({error}); give '
                         f'--params-file') from None


def with_overrides(config, overrides):
    """`config` with some ik_node values replaced (the tension options of the commands),
    each checked like a parameter."""
    specs = params.NODE_SPECS['ik_node']
    try:
        checked = {name: params.check_value(name, specs[name], value)
                   for name, value in overrides.items()}
        return Config({**config.values, **checked}, config.geometry, config.source)
    except params.ParameterError as error:
        raise UsageError(str(error)) from None
