<?xml version="1.0" encoding="UTF-8"?>
<!--
  kuri-customizer's Fast DDS profile: ROS 2 traffic on the loopback interface only.

  One UDPv4 transport whose interfaces are restricted to 127.0.0.1, no built-in transports (so no
  shared-memory and no unrestricted UDP transport), no multicast locators, discovery through the
  unicast initial peer 127.0.0.1. Every socket a participant binds is on 127.0.0.1.
  kuri_customizer.robot.ros2_middleware (loopback_environment, apply_loopback) points
  FASTDDS_DEFAULT_PROFILES_FILE at this file.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>kuri_loopback_udpv4</transport_id>
        <type>UDPv4</type>
        <!-- participants probed per initial peer (participant ids 0..15 on 127.0.0.1) -->
        <maxInitialPeersRange>16</maxInitialPeersRange>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1" netmask_filter="OFF"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="kuri_loopback" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>kuri_loopback_udpv4</transport_id>
        </userTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
