<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for abgs_ros's nodes (abgs_ros/ros/transport/env.py points
  FASTDDS_DEFAULT_PROFILES_FILE here unless you set it, or FASTRTPS_DEFAULT_PROFILES_FILE,
  yourself; docs/design.md section 12 says why).

  A reliable writer repairs a sample a reader missed (a shared-memory port that
  overflowed while the reader's process waited for a core) only when it next sends a
  heartbeat.  Fast DDS's default period is 3 s: at 1000 steps a second the writer's
  2000-sample history has moved on by then, and the sample is lost for good (the
  recorder says so and the run fails), or a controller waits past the plant's fallback
  timeout.  Every 20 ms, a repair comes within a few dozen steps.  ROS QoS (history,
  depth, reliability, durability) still comes from the nodes.

  A participant that announces itself every second and is dropped after 6 s of silence
  (Fast DDS: every 3 s, dropped after 20 s): a killed node leaves its peers' graph within
  6 s.  Until then its readers stay matched, and every publish to a dead reader's full
  shared-memory port costs time: a plant whose controller was killed stepped at 2.2 ms
  instead of 0.8 ms until the lease ran out (docs/design.md section 12).
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="abgs_default_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration>
              <sec>6</sec>
              <nanosec>0</nanosec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>1</sec>
              <nanosec>0</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="abgs_default_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>20000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
