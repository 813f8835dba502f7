"""The `make demo` job until the simulated cell exists: two real nodes exchange depth images.

Starts `depth_test_pattern` and `topic_echo` as separate processes over DDS and prints what
arrived. Exits 0 when every expected frame arrived, 1 otherwise.
"""

import sys

from bubble_msgs_py.contract import DEPTH_IMAGE
from bubble_msgs_py.process_group import module_command, ProcessGroup

FRAMES = 5
TIMEOUT_S = 30.0


def main():
    topic = DEPTH_IMAGE['left'].name
    with ProcessGroup(echo=True) as group:
        group.start('depth_test_pattern',
                    module_command('bubble_msgs_py.depth_test_pattern_node', '--rate', 5))
        echo = group.start('topic_echo', module_command(
            'bubble_msgs_py.topic_echo_node', topic, '--count', FRAMES, '--timeout', TIMEOUT_S))
        status = echo.wait(TIMEOUT_S + 10)
    if status == 0:
        print(f'demo: {FRAMES} depth frames arrived intact on {topic} across processes')
        return 0
    print(f'demo: depth frames did not arrive on {topic} (topic_echo status {status})')
    return 1


if __name__ == '__main__':
    sys.exit(main())
