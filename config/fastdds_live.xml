<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for the live node and the robot's publishers (camera driver, TF):
  reliable writers announce what they sent every 100 ms instead of every 3 s, so a sample lost
  on the way (a shared-memory port full while 900 kB images go through) is repaired within
  about 100 ms; until then the reader holds every later sample of that topic back.
  export FASTDDS_DEFAULT_PROFILES_FILE=/path/to/config/fastdds_live.xml (README, "Live on the robot").
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="socialnav_live_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
