"""The runner's link to the rig: a node in the runner's process that commands the rig
exactly as ``ros2 topic pub`` does, watches its joint states and disk readings (and the
model's joint states), and calls the reset services of the rig (``~/reset``) and of the
model node (``~/reset_history``), and asks the recorder what it has matched
(``~/matched``).
"""
from __future__ import annotations

import json
import math
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ctr_msgs_py import contract, messages
from ctr_msgs_py.node import wait_acknowledged

from ..rig import ROTATION_TOLERANCE, TRANSLATION_TOLERANCE, at_rest, on_target

__all__ = ['RigLink', 'RIG_RESET', 'MODEL_RESET_HISTORY', 'RECORDER_MATCHED', 'unmatched_line']

RIG_RESET = f'/{contract.RIG_NODE}/reset'
"""The rig driver's reset: rotation 0 at once, translation kept, hysteresis relaxed."""
MODEL_RESET_HISTORY = f'/{contract.MODEL_NODE}/reset_history'
"""The model node's reset of its reading history, relaxed at its current input."""
RECORDER_MATCHED = f'/{contract.RECORDER_NODE}/matched'
"""The recorder's ``{topic: publishers matched}`` (JSON in a Trigger's message)."""


def unmatched_line(unmatched: dict[str, tuple[int, int]], timeout: float) -> str:
    """One line naming the topics whose publishers the recorder has not all matched."""
    listing = ', '.join(f'{topic} ({matched} of {publishers} matched)'
                        for topic, (matched, publishers) in unmatched.items())
    return (f'the recorder did not match every publisher of {listing} within {timeout:g} s '
            f"(see {contract.RECORDER_NODE}'s log): their messages would be missing from the bag")


class RigLink:
    """The runner's node: command publishers, rig subscriptions, settle detection."""

    def __init__(self, command_topic: str):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(contract.EXPERIMENT_NODE, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.command_topic = command_topic
        if command_topic == contract.JOINT_COMMANDS:
            self.pub_rotation = self.node.create_publisher(JointState, contract.JOINT_COMMANDS,
                                                           contract.COMMAND_QOS)
        else:
            self.pub_rotation = self.node.create_publisher(Float64, contract.ROTATION_COMMAND,
                                                           contract.COMMAND_QOS)
        self.pub_translation = self.node.create_publisher(Float64, contract.TRANSLATION_COMMAND,
                                                          contract.COMMAND_QOS)
        self.node.create_subscription(JointState, contract.RIG_JOINT_STATES, self._on_joints,
                                      contract.STATE_QOS)
        self.node.create_subscription(Float64, contract.RIG_DISK_READING, self._on_disk,
                                      contract.STATE_QOS)
        self.node.create_subscription(JointState, contract.MODEL_JOINT_STATES, self._on_model,
                                      contract.PREDICTION_QOS)
        self._services = {name: self.node.create_client(Trigger, name)
                          for name in (RIG_RESET, MODEL_RESET_HISTORY, RECORDER_MATCHED)}
        self.model_rotation = math.nan   # the input of the model's latest prediction, rad
        self.model_translation = math.nan  # m
        self.model_count = 0             # the model's joint states received
        self.model_stamp = -1            # ns, the latest of them
        self.command_stamp = 0           # ns, when the last command was sent
        self.seq = 0
        self.joints: list[tuple[int, float, float, float, float]] = []  # seq, rot, vrot, tr, vtr
        self.joint_names: tuple[str, ...] = ()   # the joints the rig's latest joint state names
        self.disk: list[tuple[int, float]] = []
        self.translation = 0.0
        self.pub_wrench = None
        self.model_wrench: tuple[int, tuple] | None = None   # the model's latest echo: stamp ns, wrench
        self.rig_wrench_stamp: int | None = None             # the rig's wrench in force: its stamp ns

    def enable_load(self) -> None:
        """A publisher on TIP_WRENCH and what tells that the model (its echo on
        MODEL_TIP_WRENCH) and the simulated rig (its /diagnostics) have taken a wrench.
        Only for a loaded run: an unloaded run's bag has no /ctr/tip_wrench.
        """
        if self.pub_wrench is not None:
            return
        self.pub_wrench = self.node.create_publisher(WrenchStamped, contract.TIP_WRENCH,
                                                     contract.COMMAND_QOS)
        self.node.create_subscription(WrenchStamped, contract.MODEL_TIP_WRENCH, self._on_model_wrench,
                                      contract.PREDICTION_QOS)
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics,
                                      contract.DIAGNOSTICS_QOS)

    def _on_model_wrench(self, msg) -> None:
        w = msg.wrench
        self.model_wrench = (messages.stamp_ns(msg.header.stamp),
                             (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z))

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name.startswith(contract.RIG_NODE + ':'):
                for kv in status.values:
                    if kv.key == 'tip_wrench_stamp':
                        try:
                            self.rig_wrench_stamp = int(kv.value)
                        except ValueError:
                            pass

    def publish_wrench(self, wrench) -> int:
        """Publish the tip wrench (N, N m) in the base frame, stamped now; returns the stamp, ns."""
        now = self.node.get_clock().now()
        msg = WrenchStamped()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id = contract.DEFAULT_FRAME_ID
        f, m = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z, m.x, m.y, m.z = (float(v) for v in wrench)
        self.pub_wrench.publish(msg)
        return now.nanoseconds

    # -- callbacks: keep only what settle detection needs
    def _on_joints(self, msg) -> None:
        self.seq += 1
        names = list(msg.name)
        self.joint_names = tuple(names)

        def get(seq, name):
            if name in names:
                i = names.index(name)
                if i < len(seq):
                    return float(seq[i])
            return math.nan
        self.joints.append((self.seq, get(msg.position, contract.INNER_ROTATION),
                            get(msg.velocity, contract.INNER_ROTATION),
                            get(msg.position, contract.INNER_TRANSLATION),
                            get(msg.velocity, contract.INNER_TRANSLATION)))
        if len(self.joints) > 64:
            del self.joints[:32]

    def _on_disk(self, msg) -> None:
        self.seq += 1
        self.disk.append((self.seq, float(msg.data)))
        if len(self.disk) > 64:
            del self.disk[:32]

    def _on_model(self, msg) -> None:
        names = list(msg.name)
        self.model_count += 1
        self.model_stamp = messages.stamp_ns(msg.header.stamp)
        for name, attribute in ((contract.INNER_ROTATION, 'model_rotation'),
                                (contract.INNER_TRANSLATION, 'model_translation')):
            if name in names:
                i = names.index(name)
                if i < len(msg.position):
                    setattr(self, attribute, float(msg.position[i]))

    def model_at(self, rotation: float, translation: float) -> bool:
        """Whether the model's latest prediction was made for this input (rad, m)."""
        return (abs(self.model_rotation - rotation) <= 1e-12
                and abs(self.model_translation - translation) <= 1e-12)

    def model_answered(self, rotation: float, translation: float) -> bool:
        """Whether the model's latest prediction answers the last command: made for this
        input and stamped no earlier than the command was sent (the model stamps with the
        command's stamp, or its clock when the command arrived). A prediction for the same
        input made before (the same rotation twice) does not count: the command still has
        to be predicted, and a next command sent at once would supersede it.
        """
        return self.model_at(rotation, translation) and self.model_stamp >= self.command_stamp

    def spin(self, timeout: float = 0.005) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    # -- commands, exactly as `ros2 topic pub` sends them
    def command_rotation(self, rotation: float) -> int:
        now = self.node.get_clock().now()
        self.command_stamp = now.nanoseconds
        if self.command_topic == contract.JOINT_COMMANDS:
            msg = JointState()
            msg.header.stamp = now.to_msg()
            msg.name = [contract.INNER_ROTATION, contract.INNER_TRANSLATION]
            msg.position = [float(rotation), float(self.translation)]
        else:
            msg = Float64(data=float(rotation))
        mark = self.seq
        self.pub_rotation.publish(msg)
        return mark

    def command_translation(self, translation: float) -> int:
        self.command_stamp = self.node.get_clock().now().nanoseconds
        self.translation = float(translation)
        mark = self.seq
        self.pub_translation.publish(Float64(data=float(translation)))
        return mark

    # -- settle detection
    def settled(self, mark: int, rotation: float | None, translation: float | None,
                samples: int) -> bool:
        """Whether, since the message count ``mark``, a joint state showed the rig settled on
        the targets (``ctr_rig_driver.rig``), and the disk then read the same ``samples``
        times in a row.
        """
        at_rest_seq = None
        previous = None
        for seq, rot, vrot, tr, vtr in self.joints:
            if seq <= mark:
                previous = (rot, tr)
                continue
            ok = True
            if rotation is not None:
                ok &= on_target(rot, rotation, ROTATION_TOLERANCE)
                ok &= at_rest(vrot, rot, previous[0] if previous else None)
            if translation is not None:
                ok &= on_target(tr, translation, TRANSLATION_TOLERANCE)
                ok &= at_rest(vtr, tr, previous[1] if previous else None)
            previous = (rot, tr)
            if ok:
                at_rest_seq = seq
                break
        if at_rest_seq is None:
            return False
        recent = [(s, v) for s, v in self.disk if s > mark]
        if len(recent) < samples:
            return False
        last = recent[-samples:]
        return last[-1][0] > at_rest_seq and all(v == last[-1][1] for _, v in last)

    def call_trigger(self, service: str, wait, timeout: float) -> tuple[bool, str] | None:
        """Call a std_srvs/Trigger ``service``: (success, message), or None when no node
        offers it within ``timeout`` s. ``wait(predicate, timeout)`` spins until the predicate
        holds (the runner's wait, which also watches its children and stop requests).
        """
        client = self._services[service]
        if not wait(client.service_is_ready, timeout):
            return None
        future = client.call_async(Trigger.Request())
        if not wait(future.done, max(timeout, 10.0)) or future.result() is None:
            return False, f'{service} did not answer'
        result = future.result()
        return bool(result.success), str(result.message)

    def recorder_unmatched(self, topics, wait, timeout: float) -> dict[str, tuple[int, int]]:
        """Ask the recorder (``~/matched``) until its subscription to each of ``topics`` has
        matched every publisher the graph shows there, at most ``timeout`` s; returns
        ``{topic: (matched, publishers)}`` of the topics where it has not. ``wait`` as for
        :meth:`call_trigger`.
        """
        deadline = time.monotonic() + timeout
        unmatched: dict[str, tuple[int, int]] = {}
        while True:
            left = max(deadline - time.monotonic(), 0.1)
            answer = self.call_trigger(RECORDER_MATCHED, wait, left)
            try:
                counts = json.loads(answer[1]) if answer and answer[0] else {}
            except ValueError:
                counts = {}
            unmatched = {}
            for topic in topics:
                publishers = len(self.node.get_publishers_info_by_topic(topic))
                matched = int(counts.get(topic, 0)) if isinstance(counts, dict) else 0
                if matched < publishers:
                    unmatched[topic] = (matched, publishers)
            if not unmatched or time.monotonic() >= deadline:
                return unmatched
            wait(lambda: False, 0.05)

    def matched(self) -> tuple[int, int]:
        """Subscriptions matched with the (rotation, translation) command publishers: a
        node's subscription in the graph may not have matched yet, and what is published
        before it does is not delivered to it.
        """
        return (self.pub_rotation.get_subscription_count(),
                self.pub_translation.get_subscription_count())

    def heard_from_rig(self, mark: int) -> bool:
        return bool(self.joints) and self.joints[-1][0] > mark

    def subscribers(self, topic: str) -> set[str]:
        return {info.node_name for info in self.node.get_subscriptions_info_by_topic(topic)}

    def publishers(self, topic: str) -> set[str]:
        return {info.node_name for info in self.node.get_publishers_info_by_topic(topic)}

    def close(self) -> None:
        """Destroy the node once what it published has been acknowledged (a hand-read rig's
        last reading, ctr_msgs_py.node.wait_acknowledged).
        """
        try:
            wait_acknowledged(self.node)
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)
