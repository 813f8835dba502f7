r"""`deformation`: depth pairs -> deformation maps, tactile signature and imprint cloud.

Subscribes to both bubbles' depth images and camera_info and to the gripper width;
pairs left and right frames by stamp (approximate time), and publishes for each pair the
two 175x140 deformation maps, the 25x20 two-channel tactile signature and the imprint
cloud in the grasp frame, all with the depth stamp. The reference of the undeformed
membranes is the mean of the first `reference_frames` pairs after start-up, or after a
call to `~/capture_reference` (std_srvs/Trigger; capture it with the gripper empty); it
is latched on /bubbles/{left,right}/depth/reference for the controller, which turns
predicted deformations into membrane points against it. With `reference_file` set, each
captured reference is saved there and a (re)started node takes it from there instead of
capturing one: a node restarted with a tool in hand must not take the pressed membranes
for the undeformed ones.
Bad input is dropped, logged once per cause and counted on /diagnostics.

Distorted depth (the PicoFlexx drivers publish the lens's image and its coefficients in
camera_info) is undistorted before anything else, with nearest-neighbour maps built once
per calibration (`bubble_perception.undistortion`): `plumb_bob` and `rational_polynomial`;
an all-zero D costs nothing; another model with a non-zero D drops the frames, counted as
`unsupported <side> distortion`. The reference, the deformation maps and the imprint are
all of the distortion-free camera of the camera_info's K.

A depth image is checked against its side's latest camera_info: a different size, or a
different frame id where both carry one, drops it (`<side> camera_info does not match its
depth image`). `left_frame` and `right_frame`, when set, are the frame ids both the image
and the camera_info of that side must carry (`<side> depth image not in '<frame>'`, and
the same for its camera_info): they catch swapped or miswired cameras. Leave them ''
where the driver stamps one frame for every camera (pmd-royale-ros).

The topics are remapped to the drivers' as usual. code-iai's pico_flexx_driver, one per
bubble (`pico_flexx_left`, `pico_flexx_right`):

    deformation --ros-args \
        -r /bubbles/left/depth/image_raw:=/pico_flexx_left/image_depth \
        -r /bubbles/left/depth/camera_info:=/pico_flexx_left/camera_info \
        -r /bubbles/right/depth/image_raw:=/pico_flexx_right/image_depth \
        -r /bubbles/right/depth/camera_info:=/pico_flexx_right/camera_info \
        -p left_frame:=pico_flexx_left_optical_frame \
        -p right_frame:=pico_flexx_right_optical_frame

pmd-royale-ros, one node per bubble (here `/pmd_left`, `/pmd_right`), which stamps one
fixed frame for both: the same with `/pmd_left/depth_image_0`, `/pmd_left/camera_info`,
`/pmd_right/depth_image_0`, `/pmd_right/camera_info`, and the frame parameters left ''.
"""

import os
import time

from bubble_msgs_py import contract
from bubble_msgs_py.calibration import (calibration_path, CalibrationError, describe,
                                        load_calibration)
from bubble_msgs_py.health import diagnostic_array, diagnostic_status, InputHealth, OK, WARN
from bubble_msgs_py.image import metres_to_depth_image, numpy_to_image
from bubble_msgs_py.node_runner import (contract_publishers, declare_parameters,
                                        parse_node_args, spin_node, StartupError)
from bubble_msgs_py.parameters import ParameterSpec
from bubble_msgs_py.point_cloud import xyz_to_point_cloud
from bubble_msgs_py.stamp import time_to_ns
from bubble_msgs_py.subscription import subscribe_decoded
from bubble_msgs_py.sync import ApproximateTimeSynchronizer
from bubble_perception.depth_processing import Crop, reference_from_frames
from bubble_perception.imprint import ImprintParams
from bubble_perception.signature import MembraneSignature
from bubble_perception.undistortion import Undistorter, UndistortionError
import numpy as np
from rclpy.node import Node
from std_srvs.srv import Trigger
import torch

# The crop must lie in the depth image.
CROP_ROWS = (0, contract.DEPTH_SIZE[1] - contract.DEFORMATION_SIZE[1])
CROP_COLUMNS = (0, contract.DEPTH_SIZE[0] - contract.DEFORMATION_SIZE[0])
# reference_frames is read for every captured pair, so it may change at run time.
PARAMETERS = [
    ParameterSpec('reference_frames', 10, 'depth pairs averaged into the reference',
                  (1, 1000), read_only=False),
    ParameterSpec('reference_file', '', 'where to save the reference and start from it '
                  '(.npz); empty: capture at every start'),
    ParameterSpec('sync_slop', 0.02, 'largest stamp difference of a left/right pair (s)',
                  (0.0, 1.0)),
    ParameterSpec('calibration_file', '',
                  'camera extrinsics YAML; empty: bubble_msgs_py nominal'),
    ParameterSpec('crop_top', Crop().top, 'first row of the 140-row crop', CROP_ROWS),
    ParameterSpec('crop_left', Crop().left, 'first column of the 175-column crop',
                  CROP_COLUMNS),
    ParameterSpec('left_frame', '',
                  "frame id the left depth image and camera_info must carry; '': the "
                  "camera_info's (a driver that stamps one frame for all cameras)"),
    ParameterSpec('right_frame', '', 'frame id of the right camera, as left_frame'),
    ParameterSpec('min_deformation', ImprintParams().min_deformation,
                  'imprint threshold (m)', (0.0, 0.05)),
    ParameterSpec('top_fraction', ImprintParams().top_fraction,
                  'imprint: fraction of most deformed', (0.0, 1.0)),
    ParameterSpec('cluster_radius', ImprintParams().cluster_radius,
                  'imprint cluster radius (m)', (0.0, 0.1)),
]


class DeformationNode(Node):
    """The membrane-signature stage of the perception, on the contract's topics."""

    def __init__(self):
        super().__init__('deformation')
        value = self._value = declare_parameters(self, PARAMETERS)
        path = calibration_path(value('calibration_file'))
        try:
            self.calibration = load_calibration(path)
        except CalibrationError as err:
            raise StartupError(err) from None
        self.get_logger().info(f'calibration from {path}:\n{describe(self.calibration)}')
        self.crop = Crop(top=value('crop_top'), left=value('crop_left'))
        self.imprint_params = ImprintParams(min_deformation=value('min_deformation'),
                                            top_fraction=value('top_fraction'),
                                            cluster_radius=value('cluster_radius'))
        self.health = InputHealth()
        self.intrinsics, self.width, self.signature = {}, None, None
        self.info_frames = {}  # side -> frame id of its latest camera_info
        self.expected_frames = {side: value(f'{side}_frame') for side in contract.SIDES}
        self.undistorter = Undistorter()
        self.reference_frames = {side: [] for side in contract.SIDES}
        self.reference_file = value('reference_file')
        self.saved_reference = self._load_reference()
        self.timings, self.processed = {}, 0
        self.sync = ApproximateTimeSynchronizer(2, 5, int(value('sync_slop') * 1e9))
        for index, side in enumerate(contract.SIDES):
            subscribe_decoded(self, contract.DEPTH_IMAGE[side], self._depth_callback(index),
                              self.health, cause=f'bad {side} depth image')
            subscribe_decoded(self, contract.CAMERA_INFO[side], self._info_callback(side),
                              self.health, cause=f'bad {side} camera_info')
        subscribe_decoded(self, contract.GRIPPER_WIDTH, self._on_width, self.health,
                          cause='bad gripper width')
        topics = [*contract.DEFORMATION.values(), *contract.REFERENCE_DEPTH.values(),
                  contract.TACTILE, contract.IMPRINT, contract.DIAGNOSTICS]
        self.pub = contract_publishers(self, topics)
        self.create_service(Trigger, '~/capture_reference', self._on_capture)
        self.create_timer(1.0, self._publish_diagnostics)

    def _drop(self, cause, detail=''):
        self.health.drop(self.get_logger(), cause, detail)

    def _info_callback(self, side):
        expected = self.expected_frames[side]

        def callback(msg, intrinsics):
            frame = msg.header.frame_id
            if expected and frame != expected:
                return self._drop(f'{side} camera_info not in {expected!r}',
                                  f'camera_info in {frame!r}')
            self.info_frames[side] = frame
            if self.intrinsics.get(side) != intrinsics:
                self.intrinsics[side] = intrinsics
                self.signature = None  # rays change: rebuild on the next pair
        return callback

    def _on_width(self, msg, width):
        self.width = width

    def _depth_callback(self, index):
        side = contract.SIDES[index]
        expected = self.expected_frames[side]

        def callback(msg, depth):
            frame, intrinsics = msg.header.frame_id, self.intrinsics.get(side)
            if expected and frame != expected:
                return self._drop(f'{side} depth image not in {expected!r}',
                                  f'depth image in {frame!r}')
            # without camera_info the frame still pairs, with no depth, and its pair is
            # dropped as 'no camera_info yet': the pairs emitted count every pair sent, and
            # no frame goes on without its undistortion
            if intrinsics is None:
                depth = None
            else:
                info_frame = self.info_frames.get(side, '')
                if ((msg.width, msg.height) != (intrinsics.width, intrinsics.height)
                        or (frame and info_frame and frame != info_frame)):
                    return self._drop(
                        f'{side} camera_info does not match its depth image',
                        f'image {msg.width}x{msg.height} in {frame!r}, camera_info '
                        f'{intrinsics.width}x{intrinsics.height} in {info_frame!r}')
                start = time.perf_counter()
                try:
                    depth = self.undistorter.undistort(depth, intrinsics)
                except UndistortionError as err:
                    return self._drop(f'unsupported {side} distortion', err)
                self.timings['undistort_ms'] = (time.perf_counter() - start) * 1e3
            pair = self.sync.add(index, time_to_ns(msg.header.stamp), (msg.header, depth))
            if pair is not None:
                self._on_pair(pair)
        return callback

    def _load_reference(self):
        """Return {side: [depth (171, 224)]} saved in reference_file, or None."""
        if not self.reference_file or not os.path.exists(self.reference_file):
            return None
        try:
            with np.load(self.reference_file) as saved:
                reference = {side: [saved[side]] for side in contract.SIDES}
        except (OSError, ValueError, KeyError) as err:
            self._drop('unreadable reference file', f'{self.reference_file}: {err}')
            return None
        self.get_logger().info(f'reference from {self.reference_file}')
        return reference

    def _save_reference(self, depth):
        if self.reference_file:
            try:
                np.savez(self.reference_file, **depth)
            except OSError as err:
                self._drop('reference not saved', f'{self.reference_file}: {err}')

    def _on_capture(self, request, response):
        self.saved_reference = None
        self.reference_frames = {side: [] for side in contract.SIDES}
        if self.signature is not None:
            self.signature.reference = None
        response.success = True
        response.message = f'capturing the reference from the next ' \
                           f'{self._value("reference_frames")} depth pairs'
        return response

    def _on_pair(self, pair):
        (header, left), (_, right) = pair
        if left is None or right is None:
            return self._drop('no camera_info yet')
        if self.width is None:
            return self._drop('no gripper width yet')
        if self.signature is None:
            self.signature = MembraneSignature(self.intrinsics, self.calibration, self.crop,
                                               self.imprint_params)
        if not self.signature.has_reference and self.saved_reference is not None:
            self.reference_frames, self.saved_reference = self.saved_reference, None
            self._set_reference(header)
        if not self.signature.has_reference:
            return self._collect_reference(header, left, right)
        start = time.perf_counter()
        frame = self.signature.process({'left': left, 'right': right}, self.width)
        self.timings['signature_ms'] = (time.perf_counter() - start) * 1e3
        if frame.repaired:
            self.health.counts['repaired pixels'] += frame.repaired
        self._publish(header, frame)
        self.processed += 1

    def _publish_reference(self, header):
        """Latch the reference depth (uncropped, 0 where invalid), for the controller."""
        depth = {side: reference_from_frames(np.asarray(self.reference_frames[side]))[0]
                 for side in contract.SIDES}
        for side in contract.SIDES:
            self.pub[contract.REFERENCE_DEPTH[side].name].publish(metres_to_depth_image(
                depth[side], '32FC1', time_to_ns(header.stamp), contract.CAMERA_FRAMES[side]))
        return depth

    def _set_reference(self, header):
        """Make the frames in reference_frames the reference; latch and save it."""
        try:
            self.signature.set_reference(self.reference_frames)
            self._save_reference(self._publish_reference(header))
            self.get_logger().info('reference captured')
        except ValueError as err:
            self._drop('unusable reference', err)
        self.reference_frames = {side: [] for side in contract.SIDES}

    def _collect_reference(self, header, left, right):
        self.reference_frames['left'].append(np.array(left))
        self.reference_frames['right'].append(np.array(right))
        if len(self.reference_frames['left']) >= self._value('reference_frames'):
            self._set_reference(header)

    def _publish(self, header, frame):
        stamp = time_to_ns(header.stamp)
        for i, side in enumerate(contract.SIDES):
            self.pub[contract.DEFORMATION[side].name].publish(numpy_to_image(
                frame.deformation[i].numpy(), contract.DEFORMATION_ENCODING, stamp,
                contract.CAMERA_FRAMES[side]))
        tactile = np.ascontiguousarray(frame.tactile.permute(1, 2, 0).numpy())
        self.pub[contract.TACTILE.name].publish(numpy_to_image(
            tactile, contract.TACTILE_ENCODING, stamp, contract.GRASP_FRAME))
        imprint = frame.imprint.points[0][frame.imprint.mask[0]].numpy()
        self.pub[contract.IMPRINT.name].publish(xyz_to_point_cloud(imprint, stamp,
                                                                   contract.GRASP_FRAME))

    def _publish_diagnostics(self):
        ready = self.signature is not None and self.signature.has_reference
        values = {'pairs processed': self.processed, 'reference': ready,
                  **self.timings, **self.health.values(),
                  **{f'undistortion {k}': v for k, v in self.undistorter.counts.items()},
                  **{f'sync {k}': v for k, v in vars(self.sync.stats).items()}}
        status = diagnostic_status('deformation', OK if ready else WARN,
                                   'running' if ready else 'waiting for the reference', values)
        self.pub[contract.DIAGNOSTICS.name].publish(
            diagnostic_array([status], self.get_clock().now().nanoseconds))


def main(argv=None):
    parse_node_args('deformation', __doc__.split('\n')[0], PARAMETERS, argv)
    torch.set_num_threads(1)  # one frame pair at a time: threads cost more than they give
    return spin_node(DeformationNode, argv)


if __name__ == '__main__':
    raise SystemExit(main())
