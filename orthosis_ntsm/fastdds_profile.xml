<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for orthosis_ntsm's runs and tests (orthosis_ntsm/ros_env.py points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless the user set it).

  Participant: discovery. Fast DDS announces a new participant 5 times at 100 ms, then
  every 3 s.
  Python nodes that start together take about 0.5 s to come up, so a participant often
  announced itself before its peers were listening and was found only 3 s later (measured:
  two of four nodes seen after 3.6-3.9 s, in most runs). 30 announcements over 3 s make
  every node visible within about 0.7 s. Transports, the topics' ROS QoS and the LOCALHOST
  discovery range (set by ROS_AUTOMATIC_DISCOVERY_RANGE) are untouched.

  Data writers: nack suppression 10 ms instead of 0. With 0, every sample a reliable writer
  sends arms a timer that fires at once on the participant's event thread, which then
  contends for the writer's lock: measured in a lock-step run, 4-5 event-thread wake-ups
  per control period in the simulator and the controller (5650/s), and twice the
  preemptions of their main threads. With 10 ms: 680/s, and the graph's CPU time per
  simulated second 6-17 % lower (three pairs of runs). The cost: a sample lost in transport
  is resent no sooner than 10 ms after it was sent. On loopback shared memory a sample is
  lost only when a reader's port is full, and the simulator's stall republish and the
  controller's watchdogs do not rely on resends.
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
  <data_writer profile_name="orthosis_writer" is_default_profile="true">
    <times>
      <nackSupressionDuration><sec>0</sec><nanosec>10000000</nanosec></nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
