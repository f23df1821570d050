"""The parameter services of the package's nodes: rclpy's six, hardened against any request.

rclpy's own ``ParameterService`` dies on a request it cannot convert (a ``SetParameters`` with
an unknown type byte raises ``ValueError`` out of the executor: the node process exits) and
refuses an undeclared name with "Invalid access to undeclared parameter(s): []", which names
nothing.  A node of the package is created with ``start_parameter_services=False`` and calls
:func:`start_parameter_services`, which offers the same six services under the same names
(``<node>/describe_parameters``, ``get_parameters``, ``get_parameter_types``,
``list_parameters``, ``set_parameters``, ``set_parameters_atomically``; what ``ros2 param``
uses) with the same answers to a valid request, built from the node's public API only, and:

* a set request is never fatal: an unknown type, an empty or unknown name, or any error out of
  the node's own checks is refused with one line naming the parameter (``successful: false``,
  the old value kept);
* an unknown name is refused with the closest declared one, and says that no parameter can be
  added at run time.

Reads (get, describe, types) answer an unknown name as rclpy does: an empty list.
"""

from __future__ import annotations

from typing import List, Optional

from rcl_interfaces.msg import ListParametersResult, SetParametersResult
from rcl_interfaces.srv import (DescribeParameters, GetParameters, GetParameterTypes,
                                ListParameters, SetParameters, SetParametersAtomically)
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameters

from vehicle_longdyn.io.suggest import did_you_mean

_VALID_TYPES = frozenset(t.value for t in Parameter.Type)


def _one_line(text) -> str:
    return ' '.join(str(text).split())


def refusal(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


class ParameterServices:
    """The six parameter services of ``node`` (see the module docstring)."""

    def __init__(self, node):
        self._node = node
        name = node.get_name()
        for srv_type, suffix, callback in (
                (DescribeParameters, 'describe_parameters', self._describe),
                (GetParameters, 'get_parameters', self._get),
                (GetParameterTypes, 'get_parameter_types', self._types),
                (ListParameters, 'list_parameters', self._list),
                (SetParameters, 'set_parameters', self._set),
                (SetParametersAtomically, 'set_parameters_atomically', self._set_atomically)):
            node.create_service(srv_type, f'{name}/{suffix}', callback,
                                qos_profile=qos_profile_parameters)

    # ------------------------------------------------------------------ reads
    def _describe(self, request, response):
        response.descriptors = self._read(request.names, self._node.describe_parameter)
        return response

    def _get(self, request, response):
        response.values = self._read(
            request.names, lambda name: self._node.get_parameter(name).get_parameter_value())
        return response

    def _types(self, request, response):
        response.types = self._read(request.names, self._node.get_parameter_type)
        return response

    @staticmethod
    def _read(names, read_one) -> list:
        """One answer per name, or none at all when a name is unknown (rclpy's answer)."""
        try:
            return [read_one(name) for name in names]
        except Exception:  # noqa: BLE001 - undeclared or uninitialised: the empty answer
            return []

    def _list(self, request, response):
        try:
            response.result = self._node.list_parameters(list(request.prefixes),
                                                         request.depth)
        except (TypeError, ValueError):
            response.result = ListParametersResult()
        return response

    # ------------------------------------------------------------------ changes
    def _set(self, request, response):
        response.results = [self.apply([p]) for p in request.parameters]
        return response

    def _set_atomically(self, request, response):
        response.result = self.apply(list(request.parameters))
        return response

    def apply(self, messages: List) -> SetParametersResult:
        """Set ``messages`` (rcl_interfaces/Parameter) at once, or refuse with one line."""
        params = []
        for msg in messages:
            refused = self._check(msg)
            if refused is not None:
                return refused
            params.append(Parameter.from_parameter_msg(msg))
        names = ', '.join(p.name for p in params)
        try:
            result = self._node.set_parameters_atomically(params)
        except Exception as exc:  # noqa: BLE001 - a request must never end the node
            return refusal(f'{names}: refused ({type(exc).__name__}: {_one_line(exc)}); the '
                           'old value is kept')
        if not result.successful and not any(p.name in result.reason for p in params):
            # rclpy's own reasons ("Wrong parameter type, expected ...") name no parameter
            result.reason = f'{names}: {result.reason}'
        return result

    def _check(self, msg) -> Optional[SetParametersResult]:
        node, name = self._node, msg.name
        if not name:
            return refusal('a parameter name is required (got an empty name)')
        if msg.value.type not in _VALID_TYPES:
            return refusal(f'{name}: value type {msg.value.type} is not a ROS parameter type '
                           '(allowed: ' + ', '.join(t.name.lower() for t in Parameter.Type
                                                    if t.value) + ')')
        if not node.has_parameter(name):
            known = node.list_parameters([], 0).names
            return refusal(f'unknown parameter {name!r}{did_you_mean(name, known)}: '
                           f'{node.get_fully_qualified_name()} has no such parameter, and '
                           'none can be added at run time (ros2 param list '
                           f'{node.get_fully_qualified_name()})')
        return None


def start_parameter_services(node) -> ParameterServices:
    """Offer the hardened parameter services on ``node`` (created without rclpy's)."""
    return ParameterServices(node)


__all__ = ['ParameterServices', 'start_parameter_services', 'refusal']
