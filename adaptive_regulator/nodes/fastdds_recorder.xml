<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS 2.x profile of the recorder's process, loaded through FASTRTPS_DEFAULT_PROFILES_FILE
  (nodes/recorder.py).  Fast DDS caps a reader at 5000 samples (resource_limits.max_samples)
  whatever the history depth that rmw_fastrtps sets from the QoS; this makes the recorder's
  readers as deep as their QoS says, 10 000 samples (docs/recording.md, "History").
  rmw_fastrtps applies the QoS of the code (depth, reliability, durability) on top.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_reader profile_name="recorder_reader" is_default_profile="true">
      <topic>
        <resourceLimitsQos>
          <max_samples>10000</max_samples>
          <max_samples_per_instance>10000</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
    </data_reader>
  </profiles>
</dds>
