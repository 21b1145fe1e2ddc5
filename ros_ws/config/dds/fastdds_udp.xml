<?xml version="1.0" encoding="UTF-8" ?>
<!--
  SeaFuse default Fast DDS profile: UDPv4 only, no shared-memory (SHM) transport.
  Why: with Fast DDS 2.14 (ROS 2 Jazzy), a subscriber process killed with SIGKILL can leave the
  publisher's SHM transport unable to deliver large samples (camera images) to any subscriber on
  the host, also after the killed node is respawned (docs/network.md, "Shared memory and
  respawned nodes"). Over UDP the same replay recovers. Discovery is left as configured
  (ROS_AUTOMATIC_DISCOVERY_RANGE SUBNET or SYSTEM_DEFAULT: multicast on every interface).
  `seafuse launch` gives this profile to its nodes unless you set a profile yourself
  (FASTRTPS_DEFAULT_PROFILES_FILE) or the suite says `dds_profile: none`.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>seafuse_udp</transport_id>
      <type>UDPv4</type>
      <!-- 4 MiB socket buffers (Fast DDS falls back to what net.core.[rw]mem_max allows): with the
           208 KiB Linux default a 230 kB image (4 UDP fragments) was lost in 30 % of sends. -->
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="seafuse_udp" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>seafuse_udp</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
