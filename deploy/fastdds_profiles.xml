<?xml version="1.0" encoding="UTF-8" ?>
<!--
  octcal's Fast DDS 2.9 profiles (design.md §4): QoS and transports live here, not in code.
  Select with FASTRTPS_DEFAULT_PROFILES_FILE=deploy/fastdds_profiles.xml (or a service's
  profile option).

  Volumes are 16-64 MiB (512 x 128 x 1024 uint8 = 64 MiB). Fast DDS 2.9 has no LARGE_DATA
  builtin, so:
  - on one host they are delivered by data sharing (OctVolume is a bounded type): the writer
    serialises a volume once into its pool in shared memory and the reader deserialises it from
    there, nothing crosses a transport. Readers that cannot share (another type support, data
    sharing off, payload encryption) get them by UDP, fragmented by Fast DDS;
  - across hosts through UDPv4 too, with large socket buffers and an asynchronous writer,
    unpaced (Fast DDS 2.9's XML cannot declare flow controllers; tools/bench/netns-bench.sh
    measures what that costs);
  - writer and reader histories hold 1 volume each (KEEP_ALL, bounded), reused from sample to
    sample (PREALLOCATED_WITH_REALLOC), so memory stays flat; a slow detector holds the
    acquisition back instead of losing volumes (see the volume profiles).
  Every other sample, and discovery, goes by UDP, also between the processes of one host (the
  loopback interface): no participant uses Fast DDS's shared-memory (SHM) transport. Fast DDS
  2.9 gives a restarted participant the SHM port of the one killed before it, and a port found
  dead is deleted and made again while the others still write into the old one
  (eProsima/Fast-DDS#4728, not in 2.9): pairs of participants on one host then never match
  (seen as a restarted service that got no sample, and as secured pipelines whose estimator
  never heard the operator, with the ports of earlier runs left in /dev/shm). A UDP port of a dead process is
  closed by the kernel, and the next process to bind it starts clean.
  Discovery on one host is by unicast too, to the ports of participant ids 0-31 on 127.0.0.1
  (initial peers, maxInitialPeersRange; at most 32 octcal processes per host and domain), not by
  multicast: Fast DDS 2.9 reads a participant's announcements on one thread per socket, and with
  a multicast socket beside the unicast one two newly discovered peers can be handled at once;
  SecurityManager::match_builtin_endpoints then fills one shared temporary for both, and one
  peer's handshake endpoint is matched with the other's locators. That pair never authenticates:
  one side re-sent its handshake request every second and the other's replies went to every
  participant but the requester (seen with tcpdump), with nothing logged: a stuck pair in 5 of 9
  runs of the two replay tests run side by side, none in 12 since (docs/known-issues.md).
  The calibration and the distortion model are reliable and transient-local with depth 1: a
  late joiner gets the latest at once.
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
        <!-- A participant that dies (SIGKILL, a pulled cable) is dropped 5 s after its last
             announcement, and its readers with it: a dead volume reader would otherwise hold the
             acquisition's writer (KEEP_ALL) for Fast DDS's default 20 s. Announced every second. -->
        <builtin>
          <discovery_config>
            <leaseDuration><sec>5</sec></leaseDuration>
            <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>0.0.0.0</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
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
