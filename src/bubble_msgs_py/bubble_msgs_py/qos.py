"""QoS profiles: the contract's `QosSpec` <-> rclpy QoSProfile <-> rosbag2 metadata."""

from bubble_msgs_py.contract import QosSpec
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

_RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
                'best_effort': ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {'volatile': DurabilityPolicy.VOLATILE,
               'transient_local': DurabilityPolicy.TRANSIENT_LOCAL}
_UNSET = QosTime(0, 0)


def to_rclpy(spec):
    """Return an rclpy QoSProfile (keep-last) for a contract `QosSpec`."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=spec.depth,
                      reliability=_RELIABILITY[spec.reliability],
                      durability=_DURABILITY[spec.durability])


def from_rclpy(profile):
    """Return the `QosSpec` of an rclpy QoSProfile (unknown policies read as the defaults).

    Profiles learnt from the ROS graph have depth 0: DDS discovery does not carry it.
    """
    reliability = ('best_effort' if profile.reliability == ReliabilityPolicy.BEST_EFFORT
                   else 'reliable')
    durability = ('transient_local' if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                  else 'volatile')
    return QosSpec(reliability, durability, int(profile.depth))


def to_bag(spec):
    """Return the rosbags `Qos` record (offered_qos_profiles entry) for a `QosSpec`."""
    return Qos(
        history=QosHistory.KEEP_LAST, depth=spec.depth,
        reliability=(QosReliability.BEST_EFFORT if spec.reliability == 'best_effort'
                     else QosReliability.RELIABLE),
        durability=(QosDurability.TRANSIENT_LOCAL if spec.durability == 'transient_local'
                    else QosDurability.VOLATILE),
        deadline=_UNSET, lifespan=_UNSET, liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_UNSET, avoid_ros_namespace_conventions=False)


def from_bag(qos):
    """Return the `QosSpec` of a rosbags `Qos` record."""
    return QosSpec(
        'best_effort' if qos.reliability == QosReliability.BEST_EFFORT else 'reliable',
        'transient_local' if qos.durability == QosDurability.TRANSIENT_LOCAL else 'volatile',
        int(qos.depth))


def adapt_to_offers(offers, depth=10):
    """Return the `QosSpec` a subscriber or replayer should use for these offered profiles.

    As rosbag2 does: reliable only when every offer is reliable, transient-local only when
    every offer is; no offers gives the contract's default (reliable, volatile).
    """
    offers = list(offers)
    if not offers:
        return QosSpec('reliable', 'volatile', depth)
    reliable = all(o.reliability == 'reliable' for o in offers)
    latched = all(o.durability == 'transient_local' for o in offers)
    return QosSpec('reliable' if reliable else 'best_effort',
                   'transient_local' if latched else 'volatile',
                   max([depth] + [o.depth for o in offers]))
