/// @file dds_config_test.cpp
/// @brief The configuration magcal_dds hands to Cyclone: the SharedMemory override always comes
/// last (so it wins over any file), security files become file: URIs; enum names and fixed
/// char-array helpers.

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "dds/names.hpp"
#include "dds/participant.hpp"

namespace magcal::dds {
namespace {

TEST(DdsConfig, ShmDecisionIsAppendedAfterTheUserConfiguration) {
    ParticipantOptions o;
    o.config = "file:///etc/magcald/cyclonedds-shm.xml";
    const std::string off = effectiveConfig(o, false);
    EXPECT_EQ(off.rfind("file:///etc/magcald/cyclonedds-shm.xml,", 0), 0U) << off;
    EXPECT_NE(off.find("<SharedMemory><Enable>false</Enable></SharedMemory>"), std::string::npos);
    EXPECT_GT(off.find("<SharedMemory>"), off.find("cyclonedds-shm.xml"));
    EXPECT_NE(effectiveConfig(o, true).find("<Enable>true</Enable>"), std::string::npos);
    EXPECT_EQ(off.find("<Security>"), std::string::npos);
}

TEST(DdsConfig, EmptyConfigFallsBackToTheEnvironment) {
    ::setenv("CYCLONEDDS_URI", "file:///tmp/from-env.xml", 1);
    ParticipantOptions o;
    EXPECT_EQ(effectiveConfig(o, false).rfind("file:///tmp/from-env.xml,", 0), 0U);
    ::unsetenv("CYCLONEDDS_URI");
    EXPECT_EQ(effectiveConfig(o, false).rfind("<CycloneDDS>", 0), 0U);
}

TEST(DdsConfig, SecurityFilesBecomeFileUrisInASecurityFragment) {
    ParticipantOptions o;
    o.security.identityCa = "/sec/ca.pem";
    o.security.identityCertificate = "/sec/magcald.pem";
    o.security.privateKey = "file:/sec/magcald_key.pem";  // already a URI: kept as is
    o.security.governance = "/sec/governance.p7s";
    o.security.permissions = "/sec/permissions.p7s";
    ASSERT_TRUE(o.security.enabled());
    const std::string c = effectiveConfig(o, false);
    EXPECT_NE(c.find("<IdentityCA>file:/sec/ca.pem</IdentityCA>"), std::string::npos) << c;
    EXPECT_NE(c.find("<PermissionsCA>file:/sec/ca.pem</PermissionsCA>"), std::string::npos)
        << "permissions CA defaults to the identity CA";
    EXPECT_NE(c.find("<PrivateKey>file:/sec/magcald_key.pem</PrivateKey>"), std::string::npos);
    EXPECT_NE(c.find("dds_security_ac"), std::string::npos);
    EXPECT_NE(c.find("dds_security_crypto"), std::string::npos);
}

TEST(DdsNamesUnit, FixedTextIsTruncatedAndTerminated) {
    char buf[8];
    copyText(buf, "0123456789");
    EXPECT_EQ(textOf(buf), "0123456");
    EXPECT_EQ(buf[7], '\0');
    copyText(buf, "ab");
    EXPECT_EQ(textOf(buf), "ab");
    EXPECT_EQ(buf[5], '\0');
    const char full[3] = {'x', 'y', 'z'};  // no NUL: the view stops at the array end
    EXPECT_EQ(textOf(full), "xyz");
}

TEST(DdsNamesUnit, EveryRejectReasonHasAName) {
    for (int r = magcal_REJECT_NONE; r <= magcal_REJECT_DEVICE_FAULT; ++r) {
        EXPECT_NE(toString(static_cast<magcal_RejectReason>(r)), "unknown") << r;
    }
    EXPECT_EQ(toString(magcal_REJECT_NONE), "none");
    EXPECT_EQ(toString(magcal_ACK_WRONG_MODE), "wrong-mode");
}

}  // namespace
}  // namespace magcal::dds
