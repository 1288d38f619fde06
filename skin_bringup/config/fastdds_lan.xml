<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for a graph split over a LAN: DDS on one named interface, eth0, and on the
  loopback, so the processes of one host still reach each other while the LAN link is down (a
  driver on the robot's computer and what watches it there). Edit eth0 to your machine's
  interface (ip link), on every host of the graph. Built-in
  transports (UDP on every interface, shared memory) are off, so nothing bypasses the network:
  shared memory would join processes of one machine behind the LAN's back. Discovery is Fast
  DDS's simple discovery, multicast on that interface (239.255.0.1), so no host needs to know
  another's address; each host takes its own ROS_DOMAIN_ID, the same on all of them.
  A joining participant announces itself 20 times, 100 ms apart, as in the loopback profile
  (docs/decisions.md#discovery-announcements).
  Use: FASTRTPS_DEFAULT_PROFILES_FILE=<this file> on every host. The loopback profile
  (fastdds_loopback.xml) stays the default for everything on one machine.
  Tested across two network namespaces joined by a veth pair, with delay, loss and partitions
  (test/test_netns_graph.py, skin_testing.netns).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>skin_lan_udp</transport_id>
      <type>UDPv4</type>
      <interfaces>
        <allowlist>
          <interface name="eth0" netmask_filter="AUTO"/>
          <!-- The host's own processes keep talking when the LAN link goes down. -->
          <interface name="lo" netmask_filter="AUTO"/>
        </allowlist>
      </interfaces>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="skin_lan" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>skin_lan_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <!-- A lost sample of a reliable stream is repaired when its writer next sends a heartbeat: at
       Fast DDS's default 3 s period a 100 Hz stream stood still for seconds at 20 % loss. -->
  <data_writer profile_name="skin_lan_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
      <nackResponseDelay><sec>0</sec><nanosec>0</nanosec></nackResponseDelay>
    </times>
  </data_writer>
  <data_reader profile_name="skin_lan_reader" is_default_profile="true">
    <times>
      <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>
