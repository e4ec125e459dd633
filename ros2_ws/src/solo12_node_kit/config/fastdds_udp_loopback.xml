<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS for every process of the SOLO12 stack: UDPv4 on the loopback interface only, no
  shared-memory transport (solo12_node_kit.dds_environment and docs/real_robot.md, "DDS transport",
  say why and what was measured). Used with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET: under LOCALHOST,
  rmw_fastrtps_cpp replaces a participant's transports with its own (UDP and shared memory).
  The whitelist keeps discovery and data on 127.0.0.1, so the scope stays this host.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>solo12_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="solo12_udp_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>solo12_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
