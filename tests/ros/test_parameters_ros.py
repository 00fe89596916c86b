"""The parameter table drives ROS descriptors and validation in a live node."""

import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter

from sphere_common.errors import SphereError
from sphere_control.planner_node import PlannerNode
from sphere_sim.sim_node import SimNode


def test_descriptor_carries_unit_range_and_read_only(context):
    """Descriptors tell the unit and range; robot parameters are read-only."""
    node = PlannerNode(context=context)
    try:
        desc = node.describe_parameter('command_rate_hz')
        assert '[Hz]' in desc.description
        assert desc.floating_point_range[0].from_value == 1.0
        assert node.describe_parameter('robot.radius').read_only
    finally:
        node.destroy_node()


def test_out_of_range_override_raises_at_declaration(context):
    """Declaring an out-of-range value (from an override) raises."""
    with pytest.raises((InvalidParameterValueException, SphereError)):
        PlannerNode(context=context,
                    parameter_overrides=[Parameter('command_rate_hz', value=0.5)])


def test_setting_bad_values_fails_with_reason(context):
    """set_parameters returns successful=False with a reason for a bad value or choice."""
    node = SimNode(context=context, parameter_overrides=[
        Parameter('publish_clock', value=False)])
    try:
        bad_range, bad_choice, good = node.set_parameters([
            Parameter('real_time_factor', value=5000.0),
            Parameter('stream_follow', value='magic'),
            Parameter('real_time_factor', value=2.0)])
        assert not bad_range.successful
        assert not bad_choice.successful and 'stream_follow' in bad_choice.reason
        assert good.successful
        assert node.get_parameter('real_time_factor').value == 2.0
    finally:
        node.destroy_node()


def test_invalid_robot_rejected_at_start(context):
    """A robot that violates the triangle inequality stops the node with that reason."""
    with pytest.raises(SphereError, match='triangle'):
        SimNode(context=context, parameter_overrides=[
            Parameter('publish_clock', value=False),
            Parameter('robot.inertia', value=[1.0, 1.0, 3.0])])
