#include "core/result.hpp"

#include <gtest/gtest.h>

namespace {

magcal::Result<int> parsePositive(int v) {
    if (v <= 0) {
        return magcal::fail(magcal::ErrorCode::INVALID_ARGUMENT,
                            "value " + std::to_string(v) + " is not positive");
    }
    return v;
}

TEST(Result, ValueIsReturnedWhenValid) {
    auto r = parsePositive(3);
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(*r, 3);
}

TEST(Result, ErrorCarriesCodeAndMessageNamingTheValue) {
    auto r = parsePositive(-4);
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, magcal::ErrorCode::INVALID_ARGUMENT);
    EXPECT_NE(r.error().message.find("-4"), std::string::npos);
    EXPECT_EQ(magcal::toString(r.error().code), "INVALID_ARGUMENT");
}

}  // namespace
