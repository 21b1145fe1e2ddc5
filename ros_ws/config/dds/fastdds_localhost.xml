<?xml version="1.0" encoding="UTF-8" ?>
<!--
  SeaFuse host-only Fast DDS profile: UDPv4 on the loopback interface only, no SHM transport.
  For use with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT. It replaces
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, under which rmw_fastrtps always adds its own SHM
  transport (ignoring the profile's transports), which is the transport that stalls after a
  SIGKILLed subscriber (see fastdds_udp.xml). Participants using it still talk to LOCALHOST-mode
  participants on the same host (tested).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>seafuse_loopback</transport_id>
      <type>UDPv4</type>
      <!-- 4 MiB socket buffers (Fast DDS falls back to what net.core.[rw]mem_max allows): with the
           208 KiB Linux default a 230 kB image (4 UDP fragments) was lost in 30 % of sends. -->
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="seafuse_localhost" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>seafuse_loopback</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
