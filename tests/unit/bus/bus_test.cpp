// SPDX-License-Identifier: Apache-2.0
// Error paths of the Linux adapters (this machine has no SPI or GPIO) and the error types.
#include <gtest/gtest.h>

#include <cerrno>
#include <string>

#include "bus/bus_error.hpp"
#include "bus/linux_gpiod.hpp"
#include "bus/linux_spidev.hpp"

namespace magcal::bus {
namespace {

TEST(LinuxSpidev, MissingDeviceGivesNotFoundNamingThePath) {
    auto r = LinuxSpidev::open("/dev/spidev9.9", SpiConfig{});
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, BusErrc::NOT_FOUND);
    EXPECT_EQ(r.error().sysErrno, ENOENT);
    EXPECT_EQ(r.error().deviceName(), "/dev/spidev9.9");
    const std::string msg = describe(r.error(), "open");
    EXPECT_NE(msg.find("/dev/spidev9.9"), std::string::npos) << msg;
    EXPECT_NE(msg.find("errno 2"), std::string::npos) << msg;
    const Error e = toError(r.error());
    EXPECT_EQ(e.code, ErrorCode::NOT_FOUND);
    EXPECT_NE(e.message.find("/dev/spidev9.9"), std::string::npos);
}

TEST(LinuxSpidev, NonSpiNodeFailsConfigurationNamingThePath) {
    // /dev/null opens but rejects the spidev ioctls (ENOTTY): the mode request must fail.
    auto r = LinuxSpidev::open("/dev/null", SpiConfig{});
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, BusErrc::CONFIG_FAILED);
    EXPECT_NE(r.error().sysErrno, 0);
    EXPECT_EQ(r.error().deviceName(), "/dev/null");
}

TEST(LinuxSpidev, RejectsInvalidSettingsBeforeOpening) {
    SpiConfig bad;
    bad.mode = 4;
    auto r = LinuxSpidev::open("/dev/spidev0.0", bad);
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, BusErrc::INVALID_ARGUMENT);
    SpiConfig slow;
    slow.speed_hz = 10;
    EXPECT_FALSE(validate(slow, "x").has_value());
    SpiConfig bits;
    bits.bitsPerWord = 0;
    EXPECT_FALSE(validate(bits, "x").has_value());
    EXPECT_TRUE(validate(SpiConfig{}, "x").has_value());
}

TEST(LineSpec, ParsesChipAndLine) {
    auto r = parseLineSpec("gpiochip0:17");
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(r->chip, "gpiochip0");
    EXPECT_EQ(r->line, "17");
    auto named = parseLineSpec("/dev/gpiochip1:MAG_DRDY");
    ASSERT_TRUE(named.has_value());
    EXPECT_EQ(named->chip, "/dev/gpiochip1");
    EXPECT_EQ(named->line, "MAG_DRDY");
}

TEST(LineSpec, RejectsMalformedText) {
    for (const char* text : {"gpiochip0", ":17", "gpiochip0:", ""}) {
        auto r = parseLineSpec(text);
        ASSERT_FALSE(r.has_value()) << text;
        EXPECT_EQ(r.error().code, BusErrc::INVALID_ARGUMENT);
        EXPECT_EQ(r.error().deviceName(), text);
    }
}

TEST(GpiodDataReadyLine, MissingChipGivesNotFoundNamingChipAndLine) {
    auto r = GpiodDataReadyLine::open(LineSpec{"gpiochip9", "17"}, LineBias::PULL_DOWN);
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, BusErrc::NOT_FOUND);
    EXPECT_NE(r.error().sysErrno, 0);
    EXPECT_EQ(r.error().deviceName(), "gpiochip9:17");
    EXPECT_NE(describe(r.error()).find("gpiochip9:17"), std::string::npos);
}

TEST(GpiodPowerGate, MissingChipGivesNotFoundNamingChipAndLine) {
    auto r = GpiodPowerGate::open(LineSpec{"/dev/gpiochip7", "3"}, false, true);
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, BusErrc::NOT_FOUND);
    EXPECT_EQ(r.error().deviceName(), "/dev/gpiochip7:3");
}

TEST(BusError, TruncatesLongDeviceNamesWithoutOverflow) {
    const std::string longName(200, 'x');
    const BusError e = BusError::make(BusErrc::TIMEOUT, 0, longName);
    EXPECT_EQ(e.deviceName().size(), BusError::DEVICE_CHARS);
    EXPECT_EQ(toError(e).code, ErrorCode::TIMEOUT);
    EXPECT_EQ(describe(e).find("errno"), std::string::npos);  // no errno: none printed
}

TEST(BusError, ClassifiesOpenErrnos) {
    EXPECT_EQ(classifyOpenErrno(ENOENT), BusErrc::NOT_FOUND);
    EXPECT_EQ(classifyOpenErrno(ENODEV), BusErrc::NOT_FOUND);
    EXPECT_EQ(classifyOpenErrno(EACCES), BusErrc::PERMISSION_DENIED);
    EXPECT_EQ(classifyOpenErrno(EBUSY), BusErrc::BUSY);
    EXPECT_EQ(classifyOpenErrno(EIO), BusErrc::OPEN_FAILED);
    EXPECT_EQ(toError(BusError::make(BusErrc::PERMISSION_DENIED, EACCES, "d")).code,
              ErrorCode::IO_ERROR);
}

}  // namespace
}  // namespace magcal::bus
