"""Collection against the simulated cell: the sim_cell and collector command lines.

Off the cell there is no `launch`; this gives the two processes' argv (for
bubble_msgs_py.process_group) with the simulated cell set for fast collection: ten times
real time, depth at 5 Hz, no IR or board images, and empty membranes for 2.5 s after each
reset, long enough for the collector's reference frames. The collector is given the
simulated cell's reset service, ground-truth tool pose and in-grasp topic (its defaults
are the real cell's: a person feeds the tool, the grasp is judged from the membranes).
"""

from bubble_msgs_py import contract
from bubble_msgs_py.process_group import module_command, ros_args

SIM_CELL_MODULE = 'bubble_sim.sim_cell_node'
SIM_SETTINGS = {'tool_fed_after': 2.5, 'real_time_factor': 10.0, 'depth_rate': 5.0,
                'state_rate': 50.0, 'ir_rate': 0.0, 'board_rate': 0.0}
COLLECTOR_SIM_SETTINGS = {'reset_service': contract.SIM_CELL_RESET,
                          'in_grasp_topic': contract.SIM_TOOL_IN_GRASP.name,
                          'tool_pose_topic': contract.SIM_TOOL_POSE.name,
                          'feed_timeout': 30.0}


def sim_cell_command(task, tool, seed=0, **overrides):
    """Return the argv of a simulated cell set for collection."""
    return module_command(SIM_CELL_MODULE, *ros_args(
        {**SIM_SETTINGS, 'task': task, 'tool': tool, 'seed': seed, **overrides}))


def collector_command(task, bag, transitions, seed=0, **overrides):
    """Return the argv of the collector node against the simulated cell (`overrides` win)."""
    return module_command('bubble_dynamics.collector_node', *ros_args(
        {**COLLECTOR_SIM_SETTINGS, 'task': task, 'bag': str(bag), 'transitions': transitions,
         'seed': seed, **overrides}))
