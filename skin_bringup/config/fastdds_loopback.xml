<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile that keeps every DDS socket on the loopback interface.
  Built-in transports (UDP on every interface, shared memory) are off; one UDPv4 transport is
  whitelisted to 127.0.0.1, and discovery is unicast to 127.0.0.1 only (no multicast sockets).
  maxInitialPeersRange bounds how many participants per domain find each other: 32 processes.
  A joining participant announces itself 20 times, 100 ms apart (Fast DDS's default is 5): with
  several processes starting at once the first five can go unanswered, and discovery then waits
  for the next periodic announcement, 3 s later (why: docs/decisions.md#discovery-announcements).
  Use: FASTRTPS_DEFAULT_PROFILES_FILE=<this file> plus a private ROS_DOMAIN_ID per graph.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>skin_loopback_udp</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="skin_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>skin_loopback_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
      </builtin>
    </rtps>
  </participant>
</profiles>
