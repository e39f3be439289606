<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS participant settings of the Bionic Dog nodes (run_node sets FASTRTPS_DEFAULT_PROFILES_FILE to this file
     unless it is set already). A participant announces itself every 0.1 s instead of every 3 s, so a process that
     joins later (a respawned node, a `ros2` command) discovers the running nodes within a few tenths of a second; a dead
     participant is forgotten after 5 s instead of 20 s. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="bionic_dog_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>5</sec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>100000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
