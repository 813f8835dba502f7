"""What the cell's drivers publish, as the contract's topics: the camera driver families.

A family names the topics and frame ids of one kind of depth-camera driver, per bubble.
The cell's launch files remap the deformation node's and the controller's inputs with
them (`bubble_bringup.cell_nodes`), and the readers of bags recorded on a cell rename the
recorded topics back to the contract's (`bubble_msgs_py.bag.cell_bag`). No rclpy here.

Families: `contract` (the simulated cell and its bags: no remaps), `pico_flexx` (code-iai's
pico_flexx_driver, one driver per bubble, each stamping its own optical frame) and
`pmd_royale` (pmd-royale-ros, one node per bubble, one fixed frame id for every camera,
so the deformation node's frame checks stay off).
"""

from dataclasses import dataclass

from bubble_msgs_py import contract


@dataclass(frozen=True)
class CameraFamily:
    """What one camera driver family publishes, per side ('left', 'right').

    depth, camera_info: the driver's topics; frames: the frame id each camera stamps,
    which the deformation node then requires ('' where the driver stamps one frame for
    all cameras: no check), or None: the deformation node's file says.
    """

    depth: dict
    camera_info: dict
    frames: dict


def _contract(topics):
    return {side: topics[side].name for side in contract.SIDES}


CAMERAS = {
    'contract': CameraFamily(_contract(contract.DEPTH_IMAGE), _contract(contract.CAMERA_INFO),
                             None),
    'pico_flexx': CameraFamily(
        {side: f'/pico_flexx_{side}/image_depth' for side in contract.SIDES},
        {side: f'/pico_flexx_{side}/camera_info' for side in contract.SIDES},
        {side: f'pico_flexx_{side}_optical_frame' for side in contract.SIDES}),
    'pmd_royale': CameraFamily(
        {side: f'/pmd_{side}/depth_image_0' for side in contract.SIDES},
        {side: f'/pmd_{side}/camera_info' for side in contract.SIDES},
        dict.fromkeys(contract.SIDES, '')),
}
# On the cell the bubbles' cameras are PicoFlexx, and code-iai's driver is the family whose
# frame ids the deformation node can check (a swapped or miswired camera is caught).
DEFAULT_CAMERA = 'pico_flexx'


def camera_family(camera):
    """Return the `CameraFamily` named `camera`; ValueError names the known ones."""
    try:
        return CAMERAS[camera]
    except KeyError:
        raise ValueError(f'camera {camera!r} is not one of {", ".join(CAMERAS)}') from None


def camera_remaps(camera, inputs=('depth', 'camera_info')):
    """Return {contract topic: driver topic} of a family for the inputs a node reads.

    Empty for `contract`, whose topics are the contract's. The collector, which reads
    camera_info as the controller does, takes `inputs=('camera_info',)`.
    """
    family = camera_family(camera)
    remaps = {}
    for side in contract.SIDES:
        for kind, contract_topics, driver_topics in (
                ('depth', contract.DEPTH_IMAGE, family.depth),
                ('camera_info', contract.CAMERA_INFO, family.camera_info)):
            if kind in inputs and driver_topics[side] != contract_topics[side].name:
                remaps[contract_topics[side].name] = driver_topics[side]
    return remaps


# `bag_record --preset`'s choices (see record_preset)
RECORD_PRESETS = ('cell', 'sim')


def record_preset(preset, camera=DEFAULT_CAMERA):
    """Return the topics to record for training and replay (`bag_record --preset`).

    `cell`: what a real cell publishes, as its drivers name it: the depth cameras of the
    family `camera` (images and camera_info), /tf and /tf_static, the force sensor's
    wrench, the fingers' joint states, the commands, the tool model, the collector's
    markers and /diagnostics; `CellBag` turns them into the contract. `sim`: the
    simulated cell's contract with its ground truth.

    Raises:
        ValueError: an unknown preset or camera family.
    """
    commands = [contract.GRIPPER_WIDTH_CMD.name, contract.CARTESIAN_DELTA_CMD.name]
    common = commands + [contract.TOOL_MODEL.name, contract.COLLECTOR_MARKER.name,
                         contract.DIAGNOSTICS.name]
    if preset == 'cell':
        family = camera_family(camera)
        cameras = [topics[side] for topics in (family.depth, family.camera_info)
                   for side in contract.SIDES]
        return cameras + [contract.TF.name, contract.TF_STATIC.name,
                          contract.SENSOR_WRENCH.name, contract.GRIPPER_JOINT_STATES.name,
                          *common]
    if preset == 'sim':
        cameras = [topics[side].name for topics in (contract.DEPTH_IMAGE, contract.CAMERA_INFO)
                   for side in contract.SIDES]
        return cameras + [contract.WRENCH.name, contract.GRASP_POSE.name,
                          contract.GRIPPER_WIDTH.name, contract.SIM_TOOL_POSE.name,
                          contract.SIM_TOOL_IN_GRASP.name, *common]
    raise ValueError(f'preset {preset!r} is not one of {", ".join(RECORD_PRESETS)}')
