"""A bag recorded on a cell, read as the contract: renamed topics, and the grasp derived.

`ros2 bag record` on a cell holds the drivers' topics, not the contract's: the depth
cameras under their driver's names, the arm's pose as /tf and /tf_static edges (or the
driver's flange pose), the wrench in the force sensor's frame, the fingers' joint states.
`CellBag` reads such a bag through the same interface as `BagReader`, so that `replay`,
the dataset builder and `perception_accuracy` take either:

- topics are renamed by a topic map: a camera driver family's (`bubble_msgs_py.drivers`;
  unless one is named, the family whose depth topics the bag holds for both bubbles) and
  `A:=B` pairs (the recorded A is read as B, as `bag_play --remap` has it);
- where the bag has no `/arm/grasp_pose`, it is derived: T_base_grasp = T_base_flange @
  T_flange_grasp, T_base_flange from the driver's `/arm/flange_pose` or else from the
  latest /tf and /tf_static edges between `base_frame` and `flange_frame`;
- where it has no `/arm/wrench`, the sensor's `/arm/sensor_wrench` is re-expressed at the
  grasp frame (T_sensor_grasp);
- where it has no `/gripper/width`, the width comes from `/gripper/joint_states` by the
  finger convention;

with the fixed transforms from the calibration YAML's `arm` section, the same conversions
as the arm and gripper bridges make live (`ArmMounting`, `bubble_msgs_py.gripper_joints`).
A bag that follows the contract reads unchanged. Derived messages come as messages even
when raw bytes are asked for; `decode` passes them through.
"""

from dataclasses import dataclass, field

from bubble_msgs_py import contract
from bubble_msgs_py.bag.errors import BagError
from bubble_msgs_py.bag.reader import BagMessage, BagReader, TopicInfo
from bubble_msgs_py.bag.typestore import jazzy_typestore, TF_MESSAGE, tf_message_transforms
from bubble_msgs_py.calibration import calibration_path, CalibrationError, load_arm_mounting
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.drivers import camera_remaps, CAMERAS
from bubble_msgs_py.gripper_joints import (FINGER_JOINTS, FingerConvention,
                                           joint_positions_to_grasp_width)
from bubble_msgs_py.pose import (matrix_to_pose_stamped, pose_stamped_to_matrix,
                                 vector_to_wrench_stamped, wrench_stamped_to_vector)
from bubble_msgs_py.stamp import time_to_ns
from bubble_msgs_py.transform_tree import TransformTree
from std_msgs.msg import Float64

TF_TOPICS = (contract.TF.name, contract.TF_STATIC.name)


@dataclass(frozen=True)
class CellBagSettings:
    """How to read a bag recorded on a cell.

    camera: the depth cameras' driver family (`contract`: the contract's names; None: the
    family whose depth topics the bag holds, see `detect_camera`). remap:
    {recorded topic: contract topic}, after the family's. calibration_file: the YAML with
    the `arm` section (None: the shipped one). base_frame, flange_frame: the tf frames
    whose chain is the flange's pose. fingers: the gripper's `FingerConvention`.
    """

    camera: str = None
    remap: dict = field(default_factory=dict)
    calibration_file: str = None
    base_frame: str = contract.BASE_FRAME
    flange_frame: str = contract.FLANGE_FRAME
    fingers: FingerConvention = FingerConvention(FINGER_JOINTS)

    def topic_map(self, camera=None):
        """Return {recorded topic: contract topic} of the family (`camera` or this one's)."""
        names = {driver: name for name, driver in
                 camera_remaps(camera or self.camera or 'contract').items()}
        names.update(self.remap)
        return names


def detect_camera(recorded, settings):
    """Return the camera family whose depth images `recorded` (topic names) holds.

    The first family (`CAMERAS`' order, the contract first) under whose topic map, with
    `settings.remap`, both bubbles' depth images are there.

    Raises:
        BagError: none is; it names the topics found and the options that say.
    """
    wanted = {contract.DEPTH_IMAGE[side].name for side in contract.SIDES}
    for camera in CAMERAS:
        names = settings.topic_map(camera)
        if wanted <= {names.get(topic, topic) for topic in recorded}:
            return camera
    raise BagError(f'no depth images of both bubbles under the topics of a known camera driver '
                   f'(topics: {", ".join(sorted(recorded)) or "none"}); pass --camera '
                   f'({", ".join(CAMERAS)}), or --remap RECORDED:=CONTRACT for '
                   f'{" and ".join(sorted(wanted))}')


class CellBag:
    """A bag (any that `BagReader` opens) read as the contract; see the module docstring.

    Attributes: `path`, `custom_data`, `time_span_ns`, `recovered`, `warnings` as
    `BagReader`'s; `topics`: {contract name: `TopicInfo`}, derived topics included;
    `derived`: {contract name: how it is derived}; `counts`: messages that could not be
    converted, by reason.

    Raises:
        BagError: as `BagReader`; the calibration cannot be read when a derivation needs
            it; two recorded topics map to one name.
    """

    def __init__(self, path, settings=CellBagSettings()):
        if settings.camera is not None and settings.camera not in CAMERAS:
            raise BagError(f'camera {settings.camera!r} is not one of {", ".join(CAMERAS)}')
        self.settings = settings
        self.reader = BagReader(path)
        self.path, self.custom_data = self.reader.path, self.reader.custom_data
        self.time_span_ns = self.reader.time_span_ns
        self.recovered, self.warnings = self.reader.recovered, self.reader.warnings
        try:
            self.camera = settings.camera or detect_camera(self.reader.topics, settings)
        except BagError as err:
            self.close()
            raise BagError(f'{self.path}: {err}') from None
        names = settings.topic_map(self.camera)
        self.renamed = {}  # contract name: recorded name
        for recorded in self.reader.topics:
            name = names.get(recorded, recorded)
            if name in self.renamed:
                self.close()
                raise BagError(f'{self.path}: both {self.renamed[name]} and {recorded} would '
                               f'be read as {name}')
            self.renamed[name] = recorded
        self.topics = {name: self.reader.topics[recorded]
                       for name, recorded in self.renamed.items()}
        self.derived, self._sources = {}, {}  # contract name: text; recorded sources
        self.counts = {}
        self._derive()

    def _derive(self):
        s, renamed = self.settings, self.renamed
        pose = contract.GRASP_POSE.name
        if pose not in renamed and contract.FLANGE_POSE.name in renamed:
            self._add(pose, [contract.FLANGE_POSE.name], f'{contract.FLANGE_POSE.name} @ '
                      "the calibration's T_flange_grasp")
        elif pose not in renamed and contract.TF.name in renamed:
            self._add(pose, [t for t in TF_TOPICS if t in renamed],
                      f"/tf {s.base_frame} -> {s.flange_frame} @ the calibration's "
                      'T_flange_grasp')
        if contract.WRENCH.name not in renamed and contract.SENSOR_WRENCH.name in renamed:
            self._add(contract.WRENCH.name, [contract.SENSOR_WRENCH.name],
                      f'{contract.SENSOR_WRENCH.name} re-expressed at the grasp frame')
        width = contract.GRIPPER_WIDTH.name
        if width not in renamed and contract.GRIPPER_JOINT_STATES.name in renamed:
            self._add(width, [contract.GRIPPER_JOINT_STATES.name],
                      f'{contract.GRIPPER_JOINT_STATES.name} by the finger convention')
        self.mounting = None
        if self.derived.keys() & {pose, contract.WRENCH.name}:
            try:
                self.mounting = load_arm_mounting(
                    calibration_path(s.calibration_file))
            except CalibrationError as err:
                self.close()
                raise BagError(f'{self.path}: {err}') from None

    def _add(self, name, sources, how):
        topic = contract.topic_by_name(name)
        count = max(self.topics[source].count for source in sources)
        self.topics[name] = TopicInfo(topic.msg_type, count)
        self.derived[name] = how
        self._sources[name] = sources

    @property
    def message_count(self):
        """The number of messages in the bag, as recorded."""
        return self.reader.message_count

    @property
    def ground_truth(self):
        """True if the bag holds the simulated cell's ground truth (the tool's pose)."""
        return contract.SIM_TOOL_POSE.name in self.topics

    def messages(self, topics=None, start_ns=None, stop_ns=None, raw=False):
        """Stream the contract's messages in time order, as `BagReader.messages`.

        `topics`: contract names (derived ones included); None: every topic.
        """
        wanted = set(self.topics) if topics is None else set(topics)
        unknown = wanted - set(self.topics)
        if unknown:
            raise BagError(f'{self.path}: no topic(s) {sorted(unknown)} in the bag')
        derive = {}  # recorded source: the contract names derived from it
        recorded = set()
        for name in wanted:
            for source in self._sources.get(name, ()):
                derive.setdefault(self.renamed[source], []).append(name)
                recorded.add(self.renamed[source])
            if name in self.renamed:
                recorded.add(self.renamed[name])
        contract_name = {rec: name for name, rec in self.renamed.items()}
        tree = TransformTree()
        for message in self.reader.messages(sorted(recorded), start_ns, stop_ns, raw=True):
            name = contract_name[message.topic]
            if message.topic in derive:
                for derived in self._derived(name, message, tree):
                    if derived.topic in wanted:
                        yield derived
            if name in wanted:
                data = message.data if raw else self.decode(message)
                yield BagMessage(name, message.msg_type, message.timestamp_ns, data)

    def _derived(self, name, message, tree):
        """Return the derived `BagMessage`s that one recorded source message gives."""
        stamp = message.timestamp_ns
        try:
            if name in TF_TOPICS:
                return self._from_tf(message, tree)
            msg = self.reader.decode(message)
            if name == contract.FLANGE_POSE.name:
                grasp = self.mounting.grasp_pose(pose_stamped_to_matrix(msg))
                return [self._message(contract.GRASP_POSE, stamp, matrix_to_pose_stamped(
                    grasp, time_to_ns(msg.header.stamp), contract.BASE_FRAME))]
            if name == contract.SENSOR_WRENCH.name:
                wrench = self.mounting.grasp_wrench(wrench_stamped_to_vector(msg))
                return [self._message(contract.WRENCH, stamp, vector_to_wrench_stamped(
                    wrench, time_to_ns(msg.header.stamp), contract.GRASP_FRAME))]
            width = joint_positions_to_grasp_width(msg.name, msg.position,
                                                   self.settings.fingers)
            return [self._message(contract.GRIPPER_WIDTH, stamp, Float64(data=width))]
        except (BagError, ContractError) as err:
            reason = f'{name}: {str(err).split(":")[0]}'
            self.counts[reason] = self.counts.get(reason, 0) + 1
            return []

    def _from_tf(self, message, tree):
        edges = tf_message_transforms(message.data)
        for parent, child, transform, edge_stamp in edges:
            tree.add(parent, child, transform, edge_stamp)
        flange = tree.lookup(self.settings.base_frame, self.settings.flange_frame)
        if flange is None or not edges:
            return []
        stamp = max(edge_stamp for *_, edge_stamp in edges)
        return [self._message(contract.GRASP_POSE, message.timestamp_ns, matrix_to_pose_stamped(
            self.mounting.grasp_pose(flange), stamp, contract.BASE_FRAME))]

    @staticmethod
    def _message(topic, stamp_ns, msg):
        return BagMessage(topic.name, topic.msg_type, stamp_ns, msg)

    def decode(self, message):
        """Return the message of a raw `BagMessage`; a derived one is already a message.

        A TFMessage, which has no rclpy class off the cell, comes as rosbags' message (the
        same fields).
        """
        if not isinstance(message.data, (bytes, bytearray, memoryview)):
            return message.data
        if message.msg_type == TF_MESSAGE:
            try:
                return jazzy_typestore().deserialize_cdr(bytes(message.data), TF_MESSAGE)
            except Exception as err:  # noqa: B902 - rosbags fails on bad bytes in many ways
                raise BagError(f'{self.path}: a message on {message.topic} is not a valid '
                               f'{TF_MESSAGE}: {err}') from None
        return self.reader.decode(message)

    def close(self):
        """Release the files."""
        self.reader.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def add_arguments(parser):
    """Add the options that say how to read a bag recorded on a cell to an argparse parser."""
    group = parser.add_argument_group('bags recorded on a cell')
    group.add_argument('--camera', default=None, choices=tuple(CAMERAS),
                       help="the depth cameras' driver family whose topics the bag holds "
                            '(default: the one whose depth topics are in the bag; contract: '
                            "the contract's names)")
    group.add_argument('--remap', action='append', default=[], metavar='A:=B',
                       help='read recorded topic A as B (repeatable), e.g. '
                            '/ft/wrench:=/arm/sensor_wrench')
    group.add_argument('--calibration', default=None,
                       help='calibration YAML with the arm section (T_flange_grasp, '
                            'T_sensor_grasp), for a bag without /arm/grasp_pose or /arm/wrench')
    group.add_argument('--base-frame', default=contract.BASE_FRAME,
                       help='tf frame of the arm base (default %(default)s)')
    group.add_argument('--flange-frame', default=contract.FLANGE_FRAME,
                       help='tf frame of the flange (default %(default)s)')


def settings_from_arguments(args):
    """Return the `CellBagSettings` of parsed `add_arguments` options.

    Raises:
        ValueError: a remap that is not A:=B.
    """
    remap = {}
    for pair in args.remap:
        recorded, sep, name = pair.partition(':=')
        if not sep or not recorded or not name:
            raise ValueError(f'--remap {pair!r}: expected RECORDED:=CONTRACT')
        remap[recorded] = name
    return CellBagSettings(args.camera, remap, args.calibration, args.base_frame,
                           args.flange_frame)
