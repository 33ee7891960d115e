// SPDX-License-Identifier: Apache-2.0
// magcald's log lines carry text from outside (a command's issuer, file names, a model string):
// no control character reaches the operator's terminal or journal raw.
#include <cstdio>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

#include "app/log.hpp"

namespace magcal::daemon {
namespace {

/// Everything the logger writes for one message.
std::string logged(std::string_view text) {
    char* buf = nullptr;
    std::size_t len = 0;
    std::FILE* out = ::open_memstream(&buf, &len);
    EXPECT_NE(out, nullptr);
    {
        Logger log(LogLevel::DEBUG, out);
        log.notice(text);
    }
    std::fclose(out);
    std::string s(buf, len);
    std::free(buf);
    return s;
}

TEST(LogHygiene, EscapeAndOtherControlCharactersAreEscaped) {
    const std::string line = logged("command 5 from 'op\x1b[2J\x07\x7f\t': accepted");
    EXPECT_EQ(line, "<5>command 5 from 'op\\x1b[2J\\x07\\x7f\\x09': accepted\n");
    for (const char c : line.substr(0, line.size() - 1)) {
        const auto u = static_cast<unsigned char>(c);
        EXPECT_FALSE(u < 0x20 || u == 0x7f) << "raw control byte " << static_cast<int>(u);
    }
}

TEST(LogHygiene, NewlinesStillBecomeSpacesAndUtf8IsKept) {
    EXPECT_EQ(logged("a\nb\rc 12 \xc2\xb5T"), "<5>a b c 12 \xc2\xb5T\n");
}

TEST(LogHygiene, AnOverLongLineOfControlCharactersIsTruncatedNotOverrun) {
    const std::string line = logged(std::string(4000, '\x1b'));
    EXPECT_LE(line.size(), 1024U);
    EXPECT_EQ(line.back(), '\n');
    EXPECT_EQ(line.find('\x1b'), std::string::npos);
    // Only whole escapes: the body is a run of "\x1b".
    EXPECT_EQ((line.size() - 4) % 4, 0U) << line.size();
}

}  // namespace
}  // namespace magcal::daemon
