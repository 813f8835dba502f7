<?xml version="1.0" encoding="UTF-8"?>
<!-- A participant that announces itself every second and is forgotten 4 s after its last
     announcement (Fast DDS's defaults: 3 s and 20 s), so that the kill test's respawns,
     which wait for the graph to forget a SIGKILLed node, wait seconds instead of a lease. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="short_lease" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>4</sec></leaseDuration>
            <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
