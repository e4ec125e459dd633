"""bringup's external mode (`make sim`) without the stack: its ROS domain rule and the command sources."""

import pytest
from solo12_sim.bringup import external_domain, parse_args
from solo12_sim.cmd_vel_courses import CmdVelCourse
from solo12_sim.stack_supervisor import DomainClaim


def test_an_environment_domain_is_used_as_given():
    assert external_domain({"ROS_DOMAIN_ID": "7"}) == (7, None)
    for bad in ("x", "-1", "300"):
        with pytest.raises(ValueError, match="expected a number 0..232"):
            external_domain({"ROS_DOMAIN_ID": bad})


def test_a_domain_held_elsewhere_is_refused_in_one_line(domain_id):
    # The fixture holds domain_id's lock, as a running session or test would.
    with pytest.raises(RuntimeError, match=f"ROS_DOMAIN_ID {domain_id} is taken") as info:
        DomainClaim((domain_id,))
    assert "\n" not in str(info.value)


def test_external_is_a_commands_choice_and_courses_publish():
    assert parse_args(["--commands", "external"]).commands == "external"
    course = CmdVelCourse("default")
    assert course.publishes and course.note(0.0) == "forward" and course.note(16.0) == "turn"


def test_node_spec_args_come_before_ros_args():
    from solo12_sim.stack_supervisor import NodeSpec, executable_path, node_command

    spec = NodeSpec("solo12_sim", "bringup", {"x": 1}, args=("--commands", "external"))
    assert node_command(spec) == [
        str(executable_path("solo12_sim", "bringup")),
        "--commands",
        "external",
        "--ros-args",
        "-p",
        "x:=1",
    ]
