<?xml version="1.0" encoding="UTF-8"?>
<!-- magcal: Cyclone DDS 0.10 with shared memory over iceoryx 2.0.3 (needs iox-roudi running
     with systemd/roudi.toml). Only the 0.10 SharedMemory elements exist: Enable, Locator,
     Prefix, LogLevel (platform-notes §0.4). SHM carries only SHM-eligible topics (raw,
     calibrated, inputs); params, status and commands stay on the network by QoS. -->
<CycloneDDS xmlns="https://cdds.io/config"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:schemaLocation="https://cdds.io/config https://raw.githubusercontent.com/eclipse-cyclonedds/cyclonedds/releases/0.10.x/etc/cyclonedds.xsd">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface autodetermine="true"/>
      </Interfaces>
      <AllowMulticast>default</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
    </Discovery>
    <SharedMemory>
      <Enable>true</Enable>
      <!-- The iceoryx locator defaults to a MAC address of a selected interface (all zeros with
           only lo); pin it on flight hardware: <Locator>02:00:00:00:00:01</Locator> -->
      <LogLevel>warn</LogLevel>
    </SharedMemory>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
