"""The cell's nodes against the simulated cell, on a cell computer without the hardware.

    ros2 launch bubble_bringup sim.launch.py [tool:=marker_20] [task:=pivoting]

`sim_cell` (bubble_sim, built in the workspace as well) speaks the drivers' topics
(`interface:=driver`), so the arm and gripper bridges sit between it and the controller as
on the cell; its cameras publish the contract's topics (no camera remaps). `autostart`
defaults to true: nothing real moves. `task`, `model`, `arm_backend` as in cell.launch.py;
`tool`: the simulated tool. The tool is fed after 10 s of empty membranes, in which the
deformation node takes its reference; `ros2 service call /sim_cell/reset
std_srvs/srv/Trigger` feeds it again. `collector:=true` (and `bag`) starts the collector in
the controller's place, as on the cell: feed with that reset, then `collector_feed --tool
NAME`.
"""

from bubble_bringup import cell_nodes
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

ARGUMENTS = (
    ('task', 'pivoting', "the simulated task and the controller's: pivoting or drawing",
     None),
    ('model', 'membrane', "the controller's dynamics model", None),
    ('tool', 'marker_20', 'the simulated tool', None),
    ('autostart', 'true', 'configure and activate the lifecycle nodes at start-up',
     ('true', 'false')),
    ('arm_backend', 'pose', "the arm bridge's driver interface", cell_nodes.ARM_BACKENDS),
    ('collector', 'false', 'start the collector (a person feeds the tool) instead of the '
     'controller', ('true', 'false')),
    ('bag', '', "the collector's bag folder ('': the file's)", None),
)


def launch_nodes(context):
    """Return the simulated cell's and the cell nodes' `Node` actions."""
    value = context.launch_configurations
    overrides = cell_nodes.merge(
        cell_nodes.launch_overrides(value['task'], value['model'], value['autostart'],
                                    value['arm_backend'], value['bag']),
        cell_nodes.sim_overrides(value['arm_backend']))
    actions = [Node(
        package='bubble_sim', executable='sim_cell', name='sim_cell', output='screen',
        emulate_tty=True, parameters=[cell_nodes.sim_cell_parameters(
            value['arm_backend'], task=value['task'], tool=value['tool'],
            tool_fed_after=cell_nodes.SIM_TOOL_FED_AFTER_S)])]
    return actions + [Node(output='screen', emulate_tty=True, **arguments)
                      for arguments in cell_nodes.launch_node_arguments(
                          overrides, 'contract', cell_nodes.started_nodes(value['collector']))]


def generate_launch_description():
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description,
                                **({'choices': list(choices)} if choices else {}))
          for name, default, description, choices in ARGUMENTS),
        OpaqueFunction(function=launch_nodes),
    ])
