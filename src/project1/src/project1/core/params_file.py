"""The robot parameters file (YAML) that calibration writes and the odometry reads.

Keys: wheel_radius, wheel_position_x, wheel_position_y, encoder_cpr, gear_ratio, and under
``ground_truth:`` marker_x, marker_y, yaw_offset, time_offset. Missing keys take the nominal
value (``complete=True``: every geometry key, and every ground_truth key if the section is
there, must be given); an unknown, non-numeric or non-positive value is an error that names
the key. A ``simulation:`` section (how simulate_bag made a bag: not robot parameters) is
skipped, so that a simulated bag's OUT.true.yaml reads like any params file.

Optional, written by the calibration: ``odometry_noise:``, the odometry's noise model
(project1.core.odometry_noise: every term finite and at least 0, all of them there), and
``amcl:``, the alphas of amcl's omni-corrected model that stand for it (loaded into amcl's
namespace by a launch file; its ``odom_alpha`` values must be finite numbers of at least 0).
"""

import math

from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import RobotGeometry
from project1.core.odometry_noise import AMCL_SECTION, NOISE_SECTION, OdometryNoise

GEOMETRY_KEYS = tuple(RobotGeometry().as_dict())
GROUND_TRUTH_KEYS = tuple(GroundTruthExtrinsics().as_dict())
SIMULATION_SECTION = 'simulation'
SECTIONS = ('ground_truth', SIMULATION_SECTION, NOISE_SECTION, AMCL_SECTION)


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
    unknown = sorted(set(data) - set(GEOMETRY_KEYS) - set(SECTIONS))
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
    parse_noise(data, source)
    try:
        return (RobotGeometry.from_mapping(data),
                GroundTruthExtrinsics.from_mapping(ground_truth))
    except ValueError as error:
        raise ParamsFileError('%s: %s' % (source, error))


def parse_noise(data, source='parameters'):
    """The OdometryNoise of a params mapping, None without an ``odometry_noise:`` section;
    ParamsFileError naming a missing, unknown, negative or non-finite term (or a bad amcl
    alpha)."""
    if not isinstance(data, dict):
        return None
    amcl = data.get(AMCL_SECTION)
    if amcl is not None:
        if not isinstance(amcl, dict):
            raise ParamsFileError('%s: %s must be a mapping of amcl parameters'
                                  % (source, AMCL_SECTION))
        for key in sorted(k for k in amcl if str(k).startswith('odom_alpha')):
            value = amcl[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0.0:
                raise ParamsFileError('%s: %s/%s must be a finite number of at least 0, got %r'
                                      % (source, AMCL_SECTION, key, value))
    if NOISE_SECTION not in data:
        return None
    try:
        return OdometryNoise.from_mapping(data[NOISE_SECTION])
    except ValueError as error:
        raise ParamsFileError('%s: %s' % (source, error))


def _read(path):
    import yaml  # (only when a params file is read: not on the offline tools' plain path)
    try:
        with open(path) as stream:
            return yaml.safe_load(stream)
    except OSError as error:
        raise ParamsFileError('cannot read params file %s: %s' % (path, error.strerror))
    except yaml.YAMLError as error:
        raise ParamsFileError('params file %s is not valid YAML: %s' % (path, error))


def load_params_file(path, complete=False):
    """(RobotGeometry, GroundTruthExtrinsics) of a params file; ParamsFileError in one line."""
    return parse_params(_read(path), source=path, complete=complete)


def load_noise_model(path):
    """The params file's OdometryNoise, or None when it has none; ParamsFileError."""
    data = _read(path)
    parse_params(data, source=path)
    return parse_noise(data, path)


def params_document(geometry, extrinsics=None, noise=None):
    data = geometry.as_dict()
    data['ground_truth'] = (extrinsics or GroundTruthExtrinsics()).as_dict()
    if noise is not None:
        data[NOISE_SECTION] = noise.as_dict()
        data[AMCL_SECTION] = noise.amcl_alphas()
    return data


def write_params_file(path, geometry, extrinsics=None, comment=None, noise=None):
    import yaml
    text = yaml.safe_dump(params_document(geometry, extrinsics, noise), default_flow_style=False,
                          sort_keys=False)
    with open(path, 'w') as stream:
        if comment:
            stream.write(''.join('# %s\n' % line for line in comment.splitlines()))
        stream.write(text)
