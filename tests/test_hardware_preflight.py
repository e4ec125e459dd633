"""odri_adapter.preflight: the one-line reasons given before ODRI ever touches the network."""

import pytest
from solo12_hardware.hardware_loop import AdapterError
from solo12_hardware.odri_adapter import preflight


def fake_net(tmp_path, **interfaces):
    """A /sys/class/net look-alike: interface name -> operstate."""
    for name, state in interfaces.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "operstate").write_text(state + "\n")
    return tmp_path


def opener_ok(interface):
    return None


def test_missing_interface_names_it_lists_present_ones_and_the_config(tmp_path):
    net = fake_net(tmp_path, eth0="up", lo="unknown")
    with pytest.raises(AdapterError) as info:
        preflight("enp3s0", "/cfg/solo12_hardware.yaml", net_dir=net, open_socket=opener_ok)
    message = str(info.value)
    assert message.startswith("interface enp3s0 does not exist (present: eth0, lo)")
    assert "set robot.interface in /cfg/solo12_hardware.yaml" in message


def test_interface_the_sdk_cannot_drive(tmp_path):
    net = fake_net(tmp_path, lo="unknown")
    with pytest.raises(AdapterError, match="neither Ethernet"):
        preflight("lo", "c.yaml", net_dir=net, open_socket=opener_ok)


def test_interface_down(tmp_path):
    net = fake_net(tmp_path, enp3s0="down")
    with pytest.raises(AdapterError, match=r"enp3s0 is down; bring it up \(sudo ip link set enp3s0 up\)"):
        preflight("enp3s0", "c.yaml", net_dir=net, open_socket=opener_ok)


def test_no_permission_for_raw_sockets_says_how_to_grant_it(tmp_path):
    net = fake_net(tmp_path, enp3s0="up")

    def refuse(interface):
        raise PermissionError(1, "Operation not permitted")

    with pytest.raises(AdapterError) as info:
        preflight("enp3s0", "c.yaml", net_dir=net, open_socket=refuse)
    message = str(info.value)
    assert message.startswith("cannot open raw socket on interface enp3s0: operation not permitted")
    assert "CAP_NET_RAW: sudo setcap cap_net_raw+ep" in message
    assert "\n" not in message


def test_usable_interface_passes(tmp_path):
    net = fake_net(tmp_path, enp3s0="up")
    preflight("enp3s0", "c.yaml", net_dir=net, open_socket=opener_ok)
