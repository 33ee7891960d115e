<?xml version="1.0" encoding="UTF-8"?>
<!-- magcal: DDS Security for magcald (authentication, access control, crypto). Append to the
     transport file: CYCLONEDDS_URI=file:///etc/magcald/cyclonedds.xml,file:///etc/magcald/sec/cyclonedds-security.xml
     Operators use the same fragment with their own certificate and key (CN=operator).
     Keys 0600, owned by magcald; certificates expire: plan re-signing (platform-notes §3). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <Security>
      <Authentication>
        <Library path="dds_security_auth" initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
        <IdentityCA>file:/etc/magcald/sec/ca.pem</IdentityCA>
        <IdentityCertificate>file:/etc/magcald/sec/magcald.pem</IdentityCertificate>
        <PrivateKey>file:/etc/magcald/sec/magcald_key.pem</PrivateKey>
      </Authentication>
      <AccessControl>
        <Library path="dds_security_ac" initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
        <PermissionsCA>file:/etc/magcald/sec/ca.pem</PermissionsCA>
        <Governance>file:/etc/magcald/sec/governance.p7s</Governance>
        <Permissions>file:/etc/magcald/sec/permissions.p7s</Permissions>
      </AccessControl>
      <Cryptographic>
        <Library path="dds_security_crypto" initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
      </Cryptographic>
    </Security>
  </Domain>
</CycloneDDS>
