<?xml version="1.0" encoding="UTF-8"?>
<!--
  fastdds_profiles.xml with one change: UDPv4 on 127.0.0.1 is the only transport (no shared
  memory).  The profile of the processes that demo, bench and the tests start
  (processes.private_env), with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT: under
  LOCALHOST rmw_fastrtps sets shared memory and UDPv4 itself, whatever a profile says.
  Shared memory blocked the plant's publish for 0.33-2.4 s in 12 of 100 controller
  SIGKILLs, this file in none beyond 104 ms (docs/nodes.md, "A publish that blocks").

  The Fast DDS 2.x profiles of every node here, loaded through FASTRTPS_DEFAULT_PROFILES_FILE
  (nodes/spin.py); rmw_fastrtps applies the QoS of the code (depth, reliability, durability)
  on top of them.
  - Readers: Fast DDS caps a reader at 5000 samples (resource_limits.max_samples) whatever
    the history depth; these limits let the recorder's readers hold their depth, 10 000
    (docs/recording.md, "History").
  - Writers: a heartbeat every 0.1 s instead of 3 s, so that reliable readers acknowledge
    (and ask again for what they missed) within 0.1 s: the lockstep plant waits for the
    acknowledgement of state 0 before time starts (sim_bridge/sim_node.py).
  - Participants: an announcement every 0.5 s instead of 3 s. A process that starts while
    another's participant stays up was sometimes found only at the next announcement:
    3.5-4 s instead of 0.4-1.5 s to its first answer, in 8 of 24 peer starts against one
    running plant; none with 0.5 s (docs/performance.md, "Discovery").
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_localhost</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="adaptive_regulator_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <userTransports><transport_id>udp_localhost</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_reader profile_name="adaptive_regulator_reader" is_default_profile="true">
      <topic>
        <resourceLimitsQos>
          <max_samples>10000</max_samples>
          <max_samples_per_instance>10000</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
    </data_reader>
    <data_writer profile_name="adaptive_regulator_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
