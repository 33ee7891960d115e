<?xml version="1.0" encoding="UTF-8"?>
<!-- magcal: Cyclone DDS 0.10 network-only configuration (the default).
     Set CYCLONEDDS_URI=file:///etc/magcald/cyclonedds.xml (or magcald --dds-config).
     magcal_dds appends <SharedMemory><Enable>false</Enable> when RouDi is absent anyway. -->
<CycloneDDS xmlns="https://cdds.io/config"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:schemaLocation="https://cdds.io/config https://raw.githubusercontent.com/eclipse-cyclonedds/cyclonedds/releases/0.10.x/etc/cyclonedds.xsd">
  <Domain id="any">
    <General>
      <Interfaces>
        <!-- Pin the payload network interface on flight hardware, e.g. name="eth0". -->
        <NetworkInterface autodetermine="true"/>
      </Interfaces>
      <AllowMulticast>default</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
    </Discovery>
    <SharedMemory>
      <Enable>false</Enable>
    </SharedMemory>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
