"""A node's ROS parameters as plain data: name, default, description, bounds, read-only.

Each node lists its parameters as `ParameterSpec`s, or as fields of a settings dataclass
marked with `parameter(...)`, so that the defaults live once, next to the code that uses
them; node_runner declares them with rclpy descriptors and lists them in `--help`. This
module needs no rclpy.
"""

from dataclasses import dataclass, fields, MISSING

_KEY = 'ros_parameter'
# A seed of numpy's and torch's generators: any non-negative ROS integer.
SEED_RANGE = (0, 2 ** 63 - 1)
# A torch device name, as bubble_perception.device resolves it: 'cuda:N' has too many
# values for `choices`, so the nodes check the name's form here (no torch needed) and its
# availability when they resolve it.
DEVICE_PATTERN = r'auto|cpu|cuda(:[0-9]+)?'
DEVICE_DESCRIPTION = ("torch device: 'auto' (CUDA where torch can use it, else the CPU), "
                      "'cpu', 'cuda' or 'cuda:N'")


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter of a node.

    `bounds` (low, high), both inclusive, for an integer or floating-point parameter where
    a range is meaningful (None: any value of the type). `choices`: the values a string
    parameter may take (None: any); a node refuses another at start-up, since a mode it does
    not know would otherwise fall through to some branch. `pattern`: a regular expression
    that a string parameter's whole value must match, for values too many to list (a
    device 'cuda:N'); refused at start-up as well. `read_only`: the node reads the
    value once, at start-up, so changing it at run time is refused rather than ignored.
    """

    name: str
    default: object
    description: str
    bounds: tuple = None
    read_only: bool = True
    choices: tuple = None
    pattern: str = None


def parameter(description, bounds=None, read_only=True, name=None, choices=None,
              pattern=None):
    """Return the metadata that makes a dataclass field a ROS parameter.

    `name`: the parameter's name where it differs from the field's (`lambda_` is
    `lambda`); the rest as `ParameterSpec`.
    """
    return {_KEY: {'description': description, 'bounds': bounds, 'read_only': read_only,
                   'name': name, 'choices': choices, 'pattern': pattern}}


def parameter_fields(settings):
    """Return [(field name, `ParameterSpec`)] of a settings dataclass's `parameter` fields."""
    specs = []
    for item in fields(settings):
        info = item.metadata.get(_KEY)
        if info is None:
            continue
        if item.default is MISSING:
            raise TypeError(f'ROS parameter field {item.name} needs a default')
        specs.append((item.name, ParameterSpec(
            info['name'] or item.name, item.default, info['description'], info['bounds'],
            info['read_only'], info['choices'], info['pattern'])))
    return specs


def dataclass_parameters(settings):
    """Return the `ParameterSpec`s of a settings dataclass's `parameter` fields, in order."""
    return [spec for _, spec in parameter_fields(settings)]


def dataclass_from_parameters(settings, value):
    """Return a `settings` dataclass with its `parameter` fields set by `value(name)`.

    `value` maps a parameter name to its value (a node's parameter lookup); the fields
    that are no parameters keep their defaults.
    """
    values = {}
    for item in fields(settings):
        info = item.metadata.get(_KEY)
        if info is not None:
            values[item.name] = value(info['name'] or item.name)
    return settings(**values)


def dataclass_to_parameters(settings):
    """Return {parameter name: value} of a settings dataclass instance's `parameter` fields.

    The inverse of `dataclass_from_parameters`: what a node would be given to take these
    settings (a tuple as a list, as ROS holds it).
    """
    values = {}
    for item in fields(settings):
        info = item.metadata.get(_KEY)
        if info is not None:
            value = getattr(settings, item.name)
            values[info['name'] or item.name] = list(value) if isinstance(value, tuple) else value
    return values
