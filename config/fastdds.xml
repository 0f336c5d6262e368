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

  A participant announces itself five times in its first half second, then every 3 s.
  A process that comes up later than that is found by the others at once, but finds
  them only at their next announcement: the plant of two of three "irst up scan,
  duration 0.5" runs waited 2.2 s longer for its last joint_states reader. Announcing
  every 0.25 s, in every process of a stack (the irst command's too: its runner reads
  joint_states, and it did not load this file before 2026-12-22), four such runs took
  1.4-2.2 s from the plant's creation to its 500th step, against 1.9-4.1 s, and
  7.6-8.6 s all told, against 10.0-13.0 s. A restarted node finds the stack as fast.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="irst_ros participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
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
