<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for the stack's processes (irst_ros.entry sets
  FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set already).

  A reliable writer's periodic heartbeat is what makes a reader acknowledge, or ask for
  what it missed. Fast DDS sends one every 3 s by default: a lost sample then waits up
  to 3 s for its repair, and a node that flushes its publishers at exit (waiting for
  every reader to acknowledge its last samples) waited 1.8 s on average. Every 100 ms
  the repair and the exit take a tenth of a second; the heartbeat is only sent while a
  sample is unacknowledged, and the lockstep loop ran as fast with it (1382-1406 steps/s
  against 1402-1405 in alternating runs).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="irst_ros writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
