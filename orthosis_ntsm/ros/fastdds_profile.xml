<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for orthosis_ntsm's loopback graphs (orthosis_ntsm/ros/env.py points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless the user set it: in the runner, the tests and
  every node started with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).

  Participant: user data over UDP on 127.0.0.1, not shared memory. Under LOCALHOST,
  rmw_fastrtps gives every participant a shared-memory and a UDP transport, and a writer
  then pushes each sample into a shared-memory port of every reader on the host, under a
  mutex that lives in that port. A process killed while it holds such a mutex leaves it
  locked, and every writer that pushes to that port waits 1 s, Fast DDS' lock timeout:
  the controller's publish of current_command blocks, and no 0 A goes out for a second
  after a simulator's SIGKILL. With a UDP default unicast locator, readers announce only
  that, and a datagram to a dead peer is dropped at once. Latency and lock-step speed stay
  within run-to-run noise of shared memory.

  Participant: discovery. Fast DDS announces a new participant 5 times at 100 ms, then
  every 3 s. Python nodes that start together take about 0.5 s to come up, so a
  participant often announced itself before its peers were listening and was found only
  3 s later. 30 announcements over 3 s make every node visible within about 0.7 s. The
  topics' ROS QoS and the LOCALHOST discovery range (set by ROS_AUTOMATIC_DISCOVERY_RANGE)
  are untouched.

  Data writers: nack suppression 10 ms instead of 0. With 0, every sample a reliable writer
  sends arms a timer that fires at once on the participant's event thread, which then
  contends for the writer's lock: 4-5 event-thread wake-ups per control period in the
  simulator and the controller. With 10 ms about an eighth of them, and the graph's CPU
  time per simulated second 6-17 % lower. The cost: a sample lost in transport is resent
  no sooner than 10 ms after it was sent. On loopback a sample is lost only when a reader's
  socket buffer is full, and the simulator's stall republish and the controller's
  watchdogs do not rely on resends.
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
      <defaultUnicastLocatorList>
        <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
      </defaultUnicastLocatorList>
    </rtps>
  </participant>
  <data_writer profile_name="orthosis_writer" is_default_profile="true">
    <times>
      <nackSupressionDuration><sec>0</sec><nanosec>10000000</nanosec></nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
