<?xml version="1.0" encoding="UTF-8"?>
<!-- magcal DDS Security permissions. Subject names: "CN=..,O=..,C=.." without spaces (§3).
     magcald: the only publisher of params/status/acks/samples; reads commands and ADCS inputs.
     operator: the only publisher of commands; reads everything magcal publishes.
     observer: ground display; reads samples, params and status; publishes nothing.
     adcs: the ADCS inputs (orbit, housekeeping, Sun vector); reads calibrated samples.
     Any other certificate from the CA (e.g. "intruder") matches no grant and is denied. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="magcald">
      <subject_name>CN=magcald,O=SatOps,C=NL</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2040-01-01T00:00:00</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
        <publish>
          <topics>
            <topic>magcal/raw</topic><topic>magcal/calibrated</topic>
            <topic>magcal/params</topic><topic>magcal/status</topic>
            <topic>magcal/command_ack</topic><topic>magcal/compare_result</topic><topic>rt/magcal/*</topic>
          </topics>
        </publish>
        <subscribe>
          <topics><topic>magcal/command</topic><topic>adcs/*</topic></topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
    <grant name="operator">
      <subject_name>CN=operator,O=SatOps,C=NL</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2040-01-01T00:00:00</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
        <publish><topics><topic>magcal/command</topic></topics></publish>
        <subscribe>
          <topics>
            <topic>magcal/raw</topic><topic>magcal/calibrated</topic>
            <topic>magcal/params</topic><topic>magcal/status</topic>
            <topic>magcal/command_ack</topic><topic>magcal/compare_result</topic><topic>rt/magcal/*</topic>
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
    <grant name="observer">
      <subject_name>CN=observer,O=SatOps,C=NL</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2040-01-01T00:00:00</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
        <subscribe>
          <topics>
            <topic>magcal/raw</topic><topic>magcal/calibrated</topic>
            <topic>magcal/params</topic><topic>magcal/status</topic><topic>rt/magcal/*</topic>
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
    <grant name="adcs">
      <subject_name>CN=adcs,O=SatOps,C=NL</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2040-01-01T00:00:00</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
        <publish><topics><topic>adcs/*</topic></topics></publish>
        <subscribe>
          <topics><topic>magcal/calibrated</topic><topic>magcal/params</topic><topic>magcal/status</topic></topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
