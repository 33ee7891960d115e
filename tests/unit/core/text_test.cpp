// Unit tests of core/text.hpp: trim() with each of the blank sets its callers pass.
#include <gtest/gtest.h>

#include <string>

#include "core/text.hpp"

namespace {

using magcal::text::ASCII_SPACE;
using magcal::text::SPACE_TAB;
using magcal::text::SPACE_TAB_CR;
using magcal::text::trim;

TEST(Text, TrimDefaultStripsEveryAsciiSpaceAtBothEnds) {
    EXPECT_EQ(trim(" \t\n\v\f\rabc def\r\n\t "), "abc def");
    EXPECT_EQ(trim("abc"), "abc");
    EXPECT_EQ(trim(""), "");
    EXPECT_EQ(trim(" \t\r\n"), "");
    EXPECT_EQ(ASCII_SPACE.size(), 6U);
}

TEST(Text, TrimKeepsInnerBlanksAndReturnsAViewOfTheSameText) {
    const std::string s = "  a  b  ";
    const std::string_view t = trim(s);
    EXPECT_EQ(t, "a  b");
    EXPECT_EQ(t.data(), s.data() + 2);
}

TEST(Text, TrimWithANarrowerSetLeavesTheOtherCharacters) {
    // SPACE_TAB keeps a carriage return and a newline (a CLI list item keeps them, and the
    // number parse that follows rejects them, as before the helper was shared).
    EXPECT_EQ(trim(" x\r", SPACE_TAB), "x\r");
    EXPECT_EQ(trim("\nx\t", SPACE_TAB), "\nx");
    // SPACE_TAB_CR: a CRLF line's end goes, a newline or form feed stays.
    EXPECT_EQ(trim("\t12.5 \r", SPACE_TAB_CR), "12.5");
    EXPECT_EQ(trim("\f12.5\r", SPACE_TAB_CR), "\f12.5");
}

static_assert(trim("  z ") == "z", "trim is usable in constant expressions");

}  // namespace
