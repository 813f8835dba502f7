"""subscribe_decoded over real DDS: a draining subscription takes a backlog in one callback.

A driver at 1 kHz outruns rclpy's executor, which takes one message per subscription for
each wait set it builds; with `drain` one executor callback takes what is queued, in order,
and an undecodable message among them is still counted, not raised.
"""

from bubble_msgs_py import contract
from bubble_msgs_py.health import InputHealth
from bubble_msgs_py.qos import to_rclpy
from bubble_msgs_py.subscription import subscribe_decoded
from geometry_msgs.msg import WrenchStamped
from helpers import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Header

DEPTH = 50
BACKLOG = 30


def backlog_callbacks(context, drain):
    """Queue BACKLOG wrenches (and one undecodable message) unseen; spin once per callback.

    Returns (the x forces received in order, executor callbacks run, the health's drops).
    """
    node = Node('drain_subscriber', context=context)
    driver = Node('drain_driver', context=context)
    health, received = InputHealth(), []
    qos = contract.QosSpec('reliable', 'volatile', DEPTH)
    subscribe_decoded(node, contract.SENSOR_WRENCH, lambda m: received.append(m.wrench.force.x),
                      health, qos=qos, drain=drain)
    publisher = driver.create_publisher(WrenchStamped, contract.SENSOR_WRENCH.name,
                                        to_rclpy(qos))
    try:
        assert spin_until([node, driver], lambda: publisher.get_subscription_count() == 1, 20)
        for k in range(BACKLOG):
            if k == BACKLOG // 2:
                publisher.publish(b'\x00\x01')  # serialized bytes that do not decode
            msg = WrenchStamped(header=Header(frame_id='ft_sensor'))
            msg.wrench.force.x = float(k)
            publisher.publish(msg)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        callbacks = 0
        while len(received) < BACKLOG and callbacks < 10 * BACKLOG:
            executor.spin_once(timeout_sec=1.0)
            callbacks += 1
        executor.shutdown()
        return received, callbacks, health.values()
    finally:
        node.destroy_node()
        driver.destroy_node()


def test_a_draining_subscription_takes_the_backlog_in_order_in_few_callbacks(rclpy_context):
    received, callbacks, drops = backlog_callbacks(rclpy_context, drain=DEPTH)
    assert received == [float(k) for k in range(BACKLOG)]
    assert callbacks < BACKLOG // 2, f'{callbacks} executor callbacks for {BACKLOG} messages'
    assert any('undecodable' in key for key in drops), drops


def test_without_drain_the_executor_takes_one_message_a_callback(rclpy_context):
    received, callbacks, _ = backlog_callbacks(rclpy_context, drain=0)
    assert received == [float(k) for k in range(BACKLOG)]
    assert callbacks >= BACKLOG
