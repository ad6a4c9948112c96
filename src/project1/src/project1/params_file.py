"""The robot parameters file (YAML) that calibration writes and the odometry reads.

Keys: wheel_radius, wheel_position_x, wheel_position_y, encoder_cpr, gear_ratio, and under
``ground_truth:`` marker_x, marker_y, yaw_offset, time_offset. Missing keys take the nominal
value (``complete=True``: every geometry key, and every ground_truth key if the section is
there, must be given); an unknown, non-numeric or non-positive value is an error that names
the key. A ``simulation:`` section (how simulate_bag made a bag: not robot parameters) is
skipped, so that a simulated bag's OUT.true.yaml reads like any params file.
"""

import yaml

from .frames import GroundTruthExtrinsics
from .kinematics import RobotGeometry

GEOMETRY_KEYS = tuple(RobotGeometry().as_dict())
GROUND_TRUTH_KEYS = tuple(GroundTruthExtrinsics().as_dict())
SIMULATION_SECTION = 'simulation'


class ParamsFileError(ValueError):
    pass


def _missing_keys(data, ground_truth):
    missing = [key for key in GEOMETRY_KEYS if key not in data]
    if ground_truth:
        missing += ['ground_truth/' + key for key in GROUND_TRUTH_KEYS if key not in ground_truth]
    return missing


def parse_params(data, source='parameters', complete=False):
    """(RobotGeometry, GroundTruthExtrinsics) from a mapping in the params file layout."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ParamsFileError('%s: expected a mapping of parameter names to numbers' % source)
    unknown = sorted(set(data) - set(GEOMETRY_KEYS) - {'ground_truth', SIMULATION_SECTION})
    if unknown:
        raise ParamsFileError('%s: unknown key(s) %s' % (source, ', '.join(map(str, unknown))))
    ground_truth = data.get('ground_truth') or {}
    if not isinstance(ground_truth, dict):
        raise ParamsFileError('%s: ground_truth must be a mapping' % source)
    unknown = sorted(set(ground_truth) - set(GROUND_TRUTH_KEYS))
    if unknown:
        raise ParamsFileError('%s: unknown key(s) ground_truth/%s'
                              % (source, ', ground_truth/'.join(map(str, unknown))))
    missing = _missing_keys(data, ground_truth) if complete else []
    if missing:
        raise ParamsFileError('%s: missing key(s) %s' % (source, ', '.join(missing)))
    try:
        return (RobotGeometry.from_mapping(data),
                GroundTruthExtrinsics.from_mapping(ground_truth))
    except ValueError as error:
        raise ParamsFileError('%s: %s' % (source, error))


def load_params_file(path, complete=False):
    """(RobotGeometry, GroundTruthExtrinsics) of a params file; ParamsFileError in one line."""
    try:
        with open(path) as stream:
            data = yaml.safe_load(stream)
    except OSError as error:
        raise ParamsFileError('cannot read params file %s: %s' % (path, error.strerror))
    except yaml.YAMLError as error:
        raise ParamsFileError('params file %s is not valid YAML: %s' % (path, error))
    return parse_params(data, source=path, complete=complete)


def params_document(geometry, extrinsics=None):
    data = geometry.as_dict()
    data['ground_truth'] = (extrinsics or GroundTruthExtrinsics()).as_dict()
    return data


def write_params_file(path, geometry, extrinsics=None, comment=None):
    text = yaml.safe_dump(params_document(geometry, extrinsics), default_flow_style=False,
                          sort_keys=False)
    with open(path, 'w') as stream:
        if comment:
            stream.write(''.join('# %s\n' % line for line in comment.splitlines()))
        stream.write(text)
