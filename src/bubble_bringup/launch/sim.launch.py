"""The cell's nodes against the simulated cell, on a cell computer without the hardware.

    ros2 launch bubble_bringup sim.launch.py [tool:=marker_20] [task:=pivoting]
        [table_height:=0.05] [base_yaw_deg:=30]

`sim_cell` (bubble_sim, built in the workspace as well) speaks the drivers' topics
(`interface:=driver`), so the arm and gripper bridges sit between it and the controller as
on the cell; its cameras publish the contract's topics (no camera remaps). `autostart`
defaults to true: nothing real moves. `task`, `model`, `arm_backend` as in cell.launch.py;
`tool`: the simulated tool. The tool is fed after 10 s of empty membranes, in which the
deformation node takes its reference; `ros2 service call /sim_cell/reset
std_srvs/srv/Trigger` feeds it again. `collector:=true` (and `bag`) starts the collector in
the controller's place, as on the cell: feed with that reset, then `collector_feed --tool
NAME`.

`table_height` (m: the table top's z in base_link) and `base_yaw_deg` (the base turned
about z against the grasp plane) stand the simulated world elsewhere than at base_link's
origin, as a lab's own table is; every node of the suite is then given the calibration of
that placement (`bubble_sim.placement`), written to a temporary folder whose path the
launch logs.
"""

from bubble_bringup import cell_nodes
from bubble_sim.placement import placed_calibration_file
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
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
    ('table_height', '0.0', "the table top's z in base_link (m)", None),
    ('base_yaw_deg', '0.0', 'the base turned about z against the grasp plane (deg)', None),
)


def number(value, name):
    """Return a launch argument's string as a float, or raise ValueError naming it."""
    try:
        return float(value)
    except ValueError:
        raise ValueError(f'{name}:={value!r} is not a number') from None


def launch_nodes(context):
    """Return the simulated cell's and the cell nodes' `Node` actions."""
    value = context.launch_configurations
    placed = {name: number(value[name], name) for name in ('table_height', 'base_yaw_deg')}
    calibration = placed_calibration_file(**placed)
    overrides = cell_nodes.merge(
        cell_nodes.launch_overrides(value['task'], value['model'], value['autostart'],
                                    value['arm_backend'], value['bag']),
        cell_nodes.sim_overrides(value['arm_backend']),
        cell_nodes.calibration_overrides(calibration))
    actions = [Node(
        package='bubble_sim', executable='sim_cell', name='sim_cell', output='screen',
        emulate_tty=True, parameters=[cell_nodes.sim_cell_parameters(
            value['arm_backend'], task=value['task'], tool=value['tool'],
            tool_fed_after=cell_nodes.SIM_TOOL_FED_AFTER_S, **placed)])]
    if calibration is not None:
        actions.insert(0, LogInfo(msg=f'the simulated cell placed at {placed}: every node '
                                      f'takes the calibration {calibration}'))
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
