"""Benchmark: the arm bridge against a driver at 1 kHz, pose (on /tf) and wrench each.

A driver stand-in publishes the flange on /tf and the sensor's wrench, each at `--rate` Hz
(1000), for `--seconds`, to an active arm bridge (a process of its own, pose backend,
streaming its target at 100 Hz), and to a baseline process that only subscribes to the
same two topics and counts. Prints, from the bridge's own count (`wrenches checked` on
/diagnostics: each one held against the wrench limit), the share of the wrenches offered
that the bridge checked, and each process's CPU time per message pair, with the bridge's
ratio to the baseline's, measured in the same run, and whether the bridge kept up (every
wrench checked and no hold). `--smoke`: 1 s at 200 Hz (a check that it runs, not a
measurement).

    .venv/bin/python benchmarks/arm_bridge_rate.py [--rate 1000] [--seconds 10] [--smoke]
"""

import argparse
import os
import platform
import sys
import time

from bubble_msgs_py.process_group import module_command, NodeProcess, ros_args
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TransformStamped, WrenchStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

BASELINE = """
import sys, rclpy
from geometry_msgs.msg import WrenchStamped
from tf2_msgs.msg import TFMessage
rclpy.init()
node = rclpy.create_node('rate_baseline')
counts = [0, 0]
node.create_subscription(TFMessage, '/tf', lambda m: counts.__setitem__(0, counts[0] + 1), 100)
node.create_subscription(WrenchStamped, '/arm/sensor_wrench',
                         lambda m: counts.__setitem__(1, counts[1] + 1), 5)
print('baseline ready', flush=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
print(f'baseline counted {counts[0]} {counts[1]}', flush=True)
"""
# s after the stream, for the last messages and a diagnostics report (1 Hz): shorter than
# the bridge's deadman here (STATE_TIMEOUT_S), so that its state is the stream's
PAUSE_S = 1.2
STATE_TIMEOUT_S = 2.0
DISCOVERY_S = 2.0  # s for a new process's subscriptions to be matched


def cpu_seconds(pid):
    """Return the CPU time (s, user and system) a process has used so far."""
    with open(f'/proc/{pid}/stat') as stat:
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def cpu_model():
    """Return this machine's CPU model name."""
    try:
        with open('/proc/cpuinfo') as info:
            for line in info:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown CPU'


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rate', type=float, default=1000.0, help='Hz of pose and of wrench')
    parser.add_argument('--seconds', type=float, default=10.0, help='how long each stream runs')
    parser.add_argument('--smoke', action='store_true', help='1 s at 200 Hz')
    args = parser.parse_args(argv)
    rate, seconds = (200.0, 1.0) if args.smoke else (args.rate, args.seconds)
    count = int(rate * seconds)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init()
    driver = Driver()
    try:
        bridge = driver.bridge_run(rate, count)
        baseline = driver.baseline_run(rate, count)
    finally:
        driver.destroy_node()
        rclpy.try_shutdown()
    print(f'arm bridge at {rate:g} Hz of pose and of wrench for {seconds:g} s '
          f'({cpu_model()}, {os.cpu_count()} cores){" (smoke size)" if args.smoke else ""}')
    print(f'offered                        {bridge["offered"]:8.0f} pairs/s to the bridge, '
          f'{baseline["offered"]:.0f} to the baseline')
    print(f'wrenches checked by the bridge {bridge["checked"]:8d} of {count} '
          f'({bridge["checked"] / count:.3f}); bridge {bridge["message"]}')
    print(f'baseline received              {baseline["counted"]} (tf, wrench) of {count}')
    print(f'CPU per pair: bridge {bridge["cpu"] / count * 1e6:7.1f} us, baseline subscriber '
          f'{baseline["cpu"] / count * 1e6:7.1f} us, ratio '
          f'{bridge["cpu"] / max(baseline["cpu"], 1e-9):.2f}')
    kept_up = bridge['checked'] == count and bridge['message'] == 'active'
    print(f'keeps up: {"yes" if kept_up else "no"} (every wrench checked, never held)')
    return 0


class Driver:
    """The driver stand-in: /tf and the wrench at a rate, lifecycle calls, diagnostics."""

    def __init__(self):
        self.node = rclpy.create_node('rate_driver')
        self.status = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_status, 10)
        self.tf_pub = self.node.create_publisher(TFMessage, '/tf', 100)
        self.wrench_pub = self.node.create_publisher(WrenchStamped, '/arm/sensor_wrench', 5)
        self.change = self.node.create_client(ChangeState, '/arm_bridge/change_state')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def _on_status(self, msg):
        for entry in msg.status:
            if entry.name == 'arm_bridge':
                self.status.update({'message': entry.message,
                                    **{kv.key: kv.value for kv in entry.values}})

    def destroy_node(self):
        self.node.destroy_node()

    def spin_for(self, duration, until=lambda: False):
        end = time.monotonic() + duration
        while time.monotonic() < end and not until():
            self.executor.spin_once(timeout_sec=0.02)

    def publish_pair(self):
        stamp = self.node.get_clock().now().to_msg()
        edge = TransformStamped(header=Header(stamp=stamp, frame_id='base_link'),
                                child_frame_id='tool0')
        edge.transform.rotation.x, edge.transform.rotation.w = 1.0, 0.0  # flange down
        edge.transform.translation.z = 0.4
        self.tf_pub.publish(TFMessage(transforms=[edge]))
        self.wrench_pub.publish(WrenchStamped(header=Header(stamp=stamp,
                                                            frame_id='ft_sensor')))

    def stream(self, rate, count):
        """Publish `count` pairs at `rate` Hz; return the rate achieved (pairs/s)."""
        start = time.perf_counter()
        for k in range(count):
            self.publish_pair()
            delay = start + (k + 1) / rate - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        return count / (time.perf_counter() - start)

    def transition(self, transition_id):
        future = self.change.call_async(ChangeState.Request(
            transition=Transition(id=transition_id)))
        self.spin_for(20, future.done)
        return future.done() and future.result().success

    def bridge_run(self, rate, count):
        """Stream to an active arm bridge; return what it checked and its CPU time."""
        bridge = NodeProcess('arm_bridge', module_command(
            'bubble_bringup.arm_bridge_node', *ros_args({'state_timeout': STATE_TIMEOUT_S})))
        try:
            if not self.change.wait_for_service(30):
                sys.exit(f'error: the bridge did not start\n{bridge.output}')
            self.spin_for(DISCOVERY_S)
            if not self.transition(Transition.TRANSITION_CONFIGURE):
                sys.exit(f'error: configure failed\n{bridge.output}')
            for _ in range(100):  # activation needs measurements
                self.publish_pair()
                self.spin_for(0.02)
                if self.transition(Transition.TRANSITION_ACTIVATE):
                    break
            else:
                sys.exit(f'error: activate failed\n{bridge.output}')
            self.spin_for(1.5, lambda: self.status.get('state') == 'active')
            checked = int(self.status.get('wrenches checked', 0))
            cpu = cpu_seconds(bridge.process.pid)
            offered = self.stream(rate, count)
            self.spin_for(PAUSE_S)
            return {'offered': offered, 'cpu': cpu_seconds(bridge.process.pid) - cpu,
                    'checked': int(self.status.get('wrenches checked', 0)) - checked,
                    'message': self.status.get('message')}
        finally:
            bridge.stop()

    def baseline_run(self, rate, count):
        """Stream to a process that only subscribes; return its counts and CPU time."""
        baseline = NodeProcess('baseline', [sys.executable, '-c', BASELINE])
        try:
            if not baseline.wait_for_line('baseline ready', 30):
                sys.exit(f'error: the baseline did not start\n{baseline.output}')
            self.spin_for(DISCOVERY_S)
            cpu = cpu_seconds(baseline.process.pid)
            offered = self.stream(rate, count)
            self.spin_for(PAUSE_S)
            cpu = cpu_seconds(baseline.process.pid) - cpu
        finally:
            baseline.stop()
        counted = baseline.wait_for_line('baseline counted', 5) or ''
        return {'offered': offered, 'cpu': cpu,
                'counted': counted.removeprefix('baseline counted ')}


if __name__ == '__main__':
    raise SystemExit(main())
