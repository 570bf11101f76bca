<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant defaults for orthosis_ntsm's runs and tests (orthosis_ntsm/ros_env.py
  points FASTRTPS_DEFAULT_PROFILES_FILE here unless the user set it).

  Discovery only. Fast DDS announces a new participant 5 times at 100 ms, then every 3 s.
  Python nodes that start together take about 0.5 s to come up, so a participant often
  announced itself before its peers were listening and was found only 3 s later (measured:
  two of four nodes seen after 3.6-3.9 s, in most runs). 30 announcements over 3 s make
  every node visible within about 0.7 s. Transports, QoS and the LOCALHOST discovery range
  (set by ROS_AUTOMATIC_DISCOVERY_RANGE) are untouched.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="orthosis_default" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>30</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
