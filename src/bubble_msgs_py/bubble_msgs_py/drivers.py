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
