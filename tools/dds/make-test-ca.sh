#!/usr/bin/env bash
# Makes a TEST DDS Security setup for magcal (platform-notes §3): one CA (identity and
# permissions; keep them separate in flight), identities for the daemon, an operator, an observer
# and a valid-but-unlisted "intruder", and the signed governance and permissions from
# systemd/security/*.xml. NOT for flight: keys are unencrypted, validity is fixed.
#   tools/dds/make-test-ca.sh OUTDIR
# Output: OUTDIR/ca.pem ca_key.pem, <name>.pem <name>_key.pem for each identity,
#         governance.p7s, permissions.p7s.
set -euo pipefail
out=${1:?usage: make-test-ca.sh OUTDIR}
here=$(cd "$(dirname "$0")/../.." && pwd)
mkdir -p "$out"
cd "$out"
umask 077
openssl ecparam -name prime256v1 -genkey -noout -out ca_key.pem
openssl req -x509 -new -key ca_key.pem -sha256 -days 3650 \
  -subj "/C=NL/O=SatOps/CN=magcal Test CA" -out ca.pem 2>/dev/null
# Subject names must appear in permissions.xml as "CN=..,O=..,C=.." without spaces (§3).
for id in magcald operator observer adcs intruder; do
  openssl ecparam -name prime256v1 -genkey -noout -out "${id}_key.pem"
  openssl req -new -key "${id}_key.pem" -subj "/C=NL/O=SatOps/CN=${id}" -out "${id}.csr" 2>/dev/null
  openssl x509 -req -in "${id}.csr" -CA ca.pem -CAkey ca_key.pem -CAcreateserial -sha256 \
    -days 3650 -out "${id}.pem" 2>/dev/null
  rm -f "${id}.csr"
done
cp "$here/systemd/security/governance.xml" "$here/systemd/security/permissions.xml" .
openssl smime -sign -text -in governance.xml -signer ca.pem -inkey ca_key.pem -out governance.p7s
openssl smime -sign -text -in permissions.xml -signer ca.pem -inkey ca_key.pem -out permissions.p7s
chmod 0644 ./*.pem ./*.p7s ./*.xml
chmod 0600 ./*_key.pem
echo "make-test-ca: wrote $(ls | wc -l) files to $out"
