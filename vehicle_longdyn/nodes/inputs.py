"""Input subscriptions that the node takes itself, at its tick (issue 14 item 4: floods).

An rclpy executor wakes for every message on a subscription it waits on, and serves one
message per subscription per round. A flood on the sim's four inputs (10 k msg/s each) then
keeps the executor busy with messages whose only effect is to replace the held value, and
the tick waits behind them. Here the input subscriptions belong to a callback group that no
executor runs (:class:`TakenByOwner`): they are not in any wait set, so a message wakes
nobody, and :meth:`PolledInputs.take` takes what is waiting when the node needs it (at the
start of every tick, and before a report or a reset): per topic, in arrival order, at most
the queue depth (keep last, ``INPUT_QOS``) per call, so a take is bounded at any input rate
and every message that is taken is handled exactly as a subscription callback would. Under a
flood the subscription's queue keeps the newest messages and the older ones are replaced.
"""

from __future__ import annotations

from typing import Callable, List, Sequence, Tuple

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle


class TakenByOwner(CallbackGroup):
    """A callback group no executor runs: its subscriptions are taken by their owner."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class PolledInputs:
    """Subscriptions of one node, taken by :meth:`take` instead of by the executor.

    ``inputs``: ``(msg_type, topic, handler)`` per subscription; ``handler(msg)`` is called for
    every message taken, in arrival order per topic.
    """

    def __init__(self, node, inputs: Sequence[Tuple[type, str, Callable]], qos):
        self._group = TakenByOwner()
        self._limit = max(1, int(qos.depth))
        self.subscriptions = [node.create_subscription(msg_type, topic, handler, qos,
                                                       callback_group=self._group)
                              for msg_type, topic, handler in inputs]
        # rcl's take without rclpy's per-call wrapping (a take runs at every tick): the
        # node's executor thread is the only one that takes, and the subscriptions are
        # destroyed with the node
        self._takes: List[Tuple[Callable, type, bool, Callable]] = [
            (sub.handle.take_message, sub.msg_type, sub.raw, handler)
            for sub, (_, _, handler) in zip(self.subscriptions, inputs)]

    def take(self) -> int:
        """Handle the messages waiting on every input (at most the depth each); return how many."""
        taken = 0
        for take_message, msg_type, raw, handler in self._takes:
            for _ in range(self._limit):
                try:
                    got = take_message(msg_type, raw)
                except InvalidHandle:       # the node is being destroyed
                    return taken
                if got is None:
                    break
                handler(got[0])
                taken += 1
        return taken


__all__ = ['PolledInputs', 'TakenByOwner']
