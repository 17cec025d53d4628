<?xml version="1.0" encoding="UTF-8" ?>
<!--
  octcal's Fast DDS 2.9 profiles for the operating room's network of hosts (docs/security.md,
  "The OR topology"): deploy/fastdds_profiles.xml with discovery as an OR network would have it.
  Every QoS and transport below is that file's (deploy_profiles_test checks that they stay the
  same); only the participant profiles differ:
  - discovery by unicast to the four hosts' fixed addresses (initial peers; a host's own
    address finds its own participants), none by multicast: the metatraffic listens on a unicast
    locator only, so Fast DDS neither sends nor joins its multicast discovery group;
  - data sharing (of volumes) stays among the processes of one host, which share its /dev/shm
    (containers: ipc: host, docker/compose.yaml); every other sample goes by UDP, as in
    the project's file.
  The addresses are those of docker/compose.yaml's network and of tests/or_topology.sh's
  namespaces: robot controller host 10.73.0.11, OCT host 10.73.0.12, segmentation workstation
  10.73.0.13, navigation host 10.73.0.14. An OR with other addresses edits them here (and
  there). Each host's participants take the well-known ports of participant ids 0-31 (Fast DDS
  sends its announcements to those, maxInitialPeersRange): at most 32 octcal processes per host
  and domain.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>octcal_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>8388608</sendBufferSize>
        <receiveBufferSize>8388608</receiveBufferSize>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="octcal_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <!-- As the project's: a dead participant dropped 5 s after its last announcement. -->
          <discovery_config>
            <leaseDuration><sec>5</sec></leaseDuration>
            <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>0.0.0.0</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>10.73.0.11</address></udpv4></locator>
            <locator><udpv4><address>10.73.0.12</address></udpv4></locator>
            <locator><udpv4><address>10.73.0.13</address></udpv4></locator>
            <locator><udpv4><address>10.73.0.14</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>octcal_udp</transport_id>
        </userTransports>
      </rtps>
    </participant>

    <!-- Small samples (every profile but the volumes') use no data sharing: a data-sharing
         writer's pool is a file of its own in /dev/shm that nobody removes when its process is
         killed, and Fast DDS 2.9's data-sharing bugs stay confined to the volume topics (one
         reader each). Security turns data sharing off on protected topics anyway. -->
    <!-- Calibration result and distortion model: durable, the latest for late joiners. -->
    <data_writer profile_name="octcal_durable">
      <qos>
        <data_sharing><kind>OFF</kind></data_sharing>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
      </topic>
    </data_writer>
    <data_reader profile_name="octcal_durable">
      <qos>
        <data_sharing><kind>OFF</kind></data_sharing>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
      </topic>
    </data_reader>

    <!-- OCT volumes: reliable and KEEP_ALL with 1 in each history (one being processed, taken
         out of the reader's history, one waiting in it, one in the writer's). The tip detection
         takes a volume only when it is ready for it, so a full reader history withholds its
         acknowledgements, the writer's history fills, and write() blocks (up to
         max_blocking_time) until a slot frees: the acquisition is paced by the detection
         through the protocol itself, nothing is dropped and memory stays bounded.
         Data sharing: the writer's pool holds max_samples + extra_samples volumes, mapped by
         every reader on the host (its pages count in their RSS). A pool slot is reused once the
         writer's history lets go of it, which is when the readers have the volume in their
         histories, not when they are done with it. The tip detection reads each volume in
         place in the pool, so the slot it reads must outlive two more writes: with 2 extra
         slots, volumes held for 25 ms while 40 were written back to back were overwritten by
         the one two after them in 37 of 40; with 3 extra none of 120 (in_place_volume_test
         holds volumes while a stream is written). Readers that copied each volume out at once
         lost none of 120 with 2 extra; histories of 2 with 1 extra lost 5 of 40. -->
    <data_writer profile_name="octcal_volumes">
      <qos>
        <reliability>
          <kind>RELIABLE</kind>
          <!-- 1 s: a refused write returns within a second, so the writer (which tries again,
               services/dds/node.h WriteWithin) notices a reader that left in the meantime. -->
          <max_blocking_time><sec>1</sec></max_blocking_time>
        </reliability>
        <durability><kind>VOLATILE</kind></durability>
        <publishMode><kind>ASYNCHRONOUS</kind></publishMode>
        <data_sharing><kind>AUTOMATIC</kind></data_sharing>
      </qos>
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <resourceLimitsQos>
          <max_samples>1</max_samples>
          <max_instances>1</max_instances>
          <max_samples_per_instance>1</max_samples_per_instance>
          <extra_samples>3</extra_samples>
        </resourceLimitsQos>
      </topic>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <!-- Every reader of volumes but a topic's one in-place reader (the recorder, `octcal echo`):
         no data sharing, the volume comes by UDP and is copied into
         the reader's own history. Fast DDS 2.9 couples the data-sharing readers of one writer
         through its pool: with two of them (the tip detection and the distortion service, on
         the one volume topic) the tiny pipeline stalled in 1 of 28 runs, and a data-sharing
         reader whose history refuses a sample can spin in ReaderPool::get_next_unread_payload
         and hang when deleted (fixed only in Fast DDS 2.14, PR 6490). So each volume topic has
         exactly one data-sharing reader (docs/faults.md). -->
    <data_reader profile_name="octcal_volumes">
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <data_sharing><kind>OFF</kind></data_sharing>
      </qos>
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <resourceLimitsQos>
          <max_samples>1</max_samples>
          <max_instances>1</max_instances>
          <max_samples_per_instance>1</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>
    <!-- The one reader of a volume topic that reads volumes in place in the writer's pool
         (services/dds/in_place_volume.h: the tip detection on octcal/oct/volume, the distortion
         service on octcal/oct/slide). -->
    <data_reader profile_name="octcal_volumes_in_place">
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <data_sharing><kind>AUTOMATIC</kind></data_sharing>
      </qos>
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <resourceLimitsQos>
          <max_samples>1</max_samples>
          <max_instances>1</max_instances>
          <max_samples_per_instance>1</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>

    <!-- The live mode of the tip detection for 4D-OCT (`octcal-tip-detection --latest`,
         docs/streaming.md): its in-place reader keeps only the newest volume (KEEP_LAST 1) and is
         BEST_EFFORT, so the writer is never held by the detection and a detection slower than the
         OCT skips to the newest volume (tracking latency stays bounded; volumes are lost).
         Not reliable: a reliable data-sharing reader of Fast DDS 2.9 acknowledges a volume only
         when the application takes it (StatefulReader::change_read_by_user; its answers to
         heartbeats skip data-sharing writers, and a volume that its history drops is not
         acknowledged), so with the writer's history of one volume the next one cannot be written
         before the detection takes the last: a reliable KEEP_LAST 1 reader paces the writer
         exactly as the lossless one does (60 of 60 volumes detected, none skipped). A best-effort
         reader counts as having each volume once it is delivered (into the pool, on one host).
         Across hosts (UDP) a volume that misses a fragment is then lost, not repaired: the next
         one is taken. Calibration runs keep the lossless profile above. Since the writer is not
         held, it reuses a pool slot whether the detection is done with it or not (the writer
         cycles through max_samples + extra_samples slots): the tip detection therefore copies each
         volume out of the pool at once and checks the slot afterwards (a reused one is reported
         as a dropped volume, never detected on), and a KEEP_LAST history never refuses a sample
         (the data-sharing spin of Fast DDS 2.9 above needs a refusal). -->
    <data_reader profile_name="octcal_volumes_latest">
      <qos>
        <reliability><kind>BEST_EFFORT</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <data_sharing><kind>AUTOMATIC</kind></data_sharing>
      </qos>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
        <resourceLimitsQos>
          <max_samples>1</max_samples>
          <max_instances>1</max_instances>
          <max_samples_per_instance>1</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>

    <!-- Small, frequent samples (robot state, tips, progress, requests): reliable, and the last
         100 kept for late joiners, so services started in any order still see a whole run. -->
    <data_writer profile_name="octcal_stream">
      <qos>
        <data_sharing><kind>OFF</kind></data_sharing>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>100</depth></historyQos>
      </topic>
    </data_writer>
    <data_reader profile_name="octcal_stream">
      <qos>
        <data_sharing><kind>OFF</kind></data_sharing>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>100</depth></historyQos>
      </topic>
    </data_reader>
    <!-- Requests and their answers: reliable but volatile (a late joiner must not act on old
         requests; the robot controller re-sends after a timeout instead). -->
    <data_writer profile_name="octcal_events">
      <qos>
        <data_sharing><kind>OFF</kind></data_sharing>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
      </qos>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>100</depth></historyQos>
      </topic>
    </data_writer>
    <data_reader profile_name="octcal_events">
      <qos>
        <data_sharing><kind>OFF</kind></data_sharing>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
      </qos>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>100</depth></historyQos>
      </topic>
    </data_reader>
  </profiles>
</dds>
