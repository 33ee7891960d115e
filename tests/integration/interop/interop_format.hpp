#pragma once
/// @file interop_format.hpp
/// @brief One text line per sample, shared by the Cyclone side (test) and the Fast DDS
/// subscriber, so "every field exact" is a string comparison. Doubles are printed as their IEEE
/// bit patterns, so NaN payloads and signed zeros are compared too.

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>

namespace magcal::interop {

class Line {
public:
    explicit Line(const char* tag) : m_text(tag) {}
    Line& u(std::uint64_t v) { return add(std::to_string(v)); }
    Line& i(std::int64_t v) { return add(std::to_string(v)); }
    Line& d(double v) {
        std::uint64_t bits = 0;
        std::memcpy(&bits, &v, sizeof bits);
        char buf[24];
        std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(bits));
        return add(buf);
    }
    template <typename Array>
    Line& ds(const Array& a, std::size_t n) {
        for (std::size_t k = 0; k < n; ++k) {
            d(a[k]);
        }
        return *this;
    }
    [[nodiscard]] const std::string& str() const noexcept { return m_text; }

private:
    Line& add(const std::string& token) {
        m_text += ' ';
        m_text += token;
        return *this;
    }
    std::string m_text;
};

}  // namespace magcal::interop
