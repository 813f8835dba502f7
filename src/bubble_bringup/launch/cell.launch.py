"""The cell: perception, controller and both bridges, each with its parameter file.

    ros2 launch bubble_bringup cell.launch.py camera:=pico_flexx task:=pivoting model:=membrane

`camera`: the bubbles' camera driver family (pico_flexx, pmd_royale, or contract where
something publishes the contract's topics); `task`, `model`: the controller's;
`autostart`: configure and activate the lifecycle nodes at start-up (default false: they
wait for `ros2 lifecycle set`, docs/cell.md "Switching on"); `arm_backend`: the arm bridge's
`backend` (pose or twist); `collector`: true starts the collector in the controller's place,
to record training transitions while a person feeds the tool (`collector_feed --tool NAME`
once it is in; the arm moves only once the bridges are activated), `bag` its bag folder;
`rviz`: true starts RViz with the cell's view.
The node list, the files and the remaps are
`bubble_bringup.cell_nodes`, which the off-cell closed loop starts as well.
"""

from bubble_bringup import cell_nodes
from bubble_msgs_py import drivers
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

ARGUMENTS = (
    ('camera', drivers.DEFAULT_CAMERA, 'camera driver family of the bubbles',
     tuple(drivers.CAMERAS)),
    ('task', 'pivoting', "the controller's task: pivoting or drawing", None),
    ('model', 'membrane', "the controller's dynamics model", None),
    ('autostart', 'false', 'configure and activate the lifecycle nodes at start-up',
     ('true', 'false')),
    ('arm_backend', 'pose', "the arm bridge's driver interface", cell_nodes.ARM_BACKENDS),
    ('collector', 'false', 'start the collector (a person feeds the tool) instead of the '
     'controller', ('true', 'false')),
    ('bag', '', "the collector's bag folder ('': the file's)", None),
    ('rviz', 'false', "start RViz with the cell's view (rviz/cell.rviz)", ('true', 'false')),
)


def launch_nodes(context):
    """Return the cell's `Node` actions for the launch arguments' values."""
    value = context.launch_configurations
    overrides = cell_nodes.launch_overrides(value['task'], value['model'], value['autostart'],
                                            value['arm_backend'], value['bag'])
    nodes = [Node(output='screen', emulate_tty=True, **arguments)
             for arguments in cell_nodes.launch_node_arguments(
                 overrides, value['camera'], cell_nodes.started_nodes(value['collector']))]
    if cell_nodes.as_bool(value['rviz']):
        nodes.append(Node(**cell_nodes.rviz_node_arguments()))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description,
                                **({'choices': list(choices)} if choices else {}))
          for name, default, description, choices in ARGUMENTS),
        OpaqueFunction(function=launch_nodes),
    ])
