<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS timing for the test suite only (tests/conftest.py points FASTRTPS_DEFAULT_PROFILES_FILE
     here, for the test process and every process it starts). Semantics are unchanged (QoS comes
     from ROS); what changes is how soon DDS repeats itself: a writer's heartbeat every 0.1 s
     instead of 3 s (an acknowledgement, or the repair of a sample sent before the reader matched,
     follows within 0.1 s), and participants announce themselves every 0.5 s instead of 3 s
     after their first burst (a process that starts while another is still starting is found
     within 0.5 s). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="ctr_test_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="ctr_test_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
