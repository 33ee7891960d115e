// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file bytes.hpp
/// @brief Little-endian record encoding for the state store (and for estimators that serialise
/// their state into an opaque blob). Fixed widths, IEEE-754 doubles bit-exact, strings and byte
/// arrays length-prefixed (u32). The reader never reads past its span: a short or malformed
/// record makes `ok()` false and every later read return zero/empty.

#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace magcal::daemon {

/// Appends encoded values to a byte vector (allocates as it grows: not for the hot path).
class ByteWriter {
public:
    ByteWriter() = default;
    /// Write into `reuse` (cleared): its capacity is kept, so re-encoding a record of the same
    /// size into the buffer it came back in allocates nothing (the state store's hand-over).
    explicit ByteWriter(std::vector<std::uint8_t>&& reuse) noexcept : m_bytes(std::move(reuse)) {
        m_bytes.clear();
    }

    void u8(std::uint8_t v) { m_bytes.push_back(v); }
    void u16(std::uint16_t v) { putLe(v, 2); }
    void u32(std::uint32_t v) { putLe(v, 4); }
    void u64(std::uint64_t v) { putLe(v, 8); }
    void i64(std::int64_t v) { putLe(static_cast<std::uint64_t>(v), 8); }
    void f64(double v) { putLe(std::bit_cast<std::uint64_t>(v), 8); }
    void boolean(bool v) { u8(v ? 1 : 0); }
    void str(std::string_view s) {
        u32(static_cast<std::uint32_t>(s.size()));
        m_bytes.insert(m_bytes.end(), s.begin(), s.end());
    }
    void bytes(std::span<const std::uint8_t> b) {
        u32(static_cast<std::uint32_t>(b.size()));
        m_bytes.insert(m_bytes.end(), b.begin(), b.end());
    }
    /// Raw bytes with no length prefix.
    void raw(std::span<const std::uint8_t> b) { m_bytes.insert(m_bytes.end(), b.begin(), b.end()); }

    const std::vector<std::uint8_t>& data() const noexcept { return m_bytes; }
    std::vector<std::uint8_t> take() noexcept { return std::move(m_bytes); }

private:
    void putLe(std::uint64_t v, int n) {
        for (int i = 0; i < n; ++i) {
            m_bytes.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
        }
    }
    std::vector<std::uint8_t> m_bytes;
};

/// Reads values written by ByteWriter from a span it does not own.
class ByteReader {
public:
    explicit ByteReader(std::span<const std::uint8_t> in) noexcept : m_in(in) {}

    std::uint8_t u8() noexcept { return static_cast<std::uint8_t>(getLe(1)); }
    std::uint16_t u16() noexcept { return static_cast<std::uint16_t>(getLe(2)); }
    std::uint32_t u32() noexcept { return static_cast<std::uint32_t>(getLe(4)); }
    std::uint64_t u64() noexcept { return getLe(8); }
    std::int64_t i64() noexcept { return static_cast<std::int64_t>(getLe(8)); }
    double f64() noexcept { return std::bit_cast<double>(getLe(8)); }
    bool boolean() noexcept {
        const std::uint8_t v = u8();
        if (v > 1) {
            m_ok = false;
        }
        return v == 1;
    }
    std::string str() {
        const std::uint32_t n = u32();
        if (!need(n)) {
            return {};
        }
        std::string s(reinterpret_cast<const char*>(m_in.data() + m_pos), n);
        m_pos += n;
        return s;
    }
    std::vector<std::uint8_t> bytes() {
        const std::uint32_t n = u32();
        if (!need(n)) {
            return {};
        }
        std::vector<std::uint8_t> b(m_in.begin() + static_cast<std::ptrdiff_t>(m_pos),
                                    m_in.begin() + static_cast<std::ptrdiff_t>(m_pos + n));
        m_pos += n;
        return b;
    }
    /// A count that must fit in the rest of the input at `minBytesEach` per element; a larger
    /// count (a corrupt length) fails the reader instead of allocating gigabytes.
    std::uint32_t count(std::size_t minBytesEach) noexcept {
        const std::uint32_t n = u32();
        if (minBytesEach > 0 && n > remaining() / minBytesEach) {
            m_ok = false;
            return 0;
        }
        return n;
    }

    bool ok() const noexcept { return m_ok; }
    std::size_t remaining() const noexcept { return m_ok ? m_in.size() - m_pos : 0; }
    /// True when everything was read and nothing is left over.
    bool finished() const noexcept { return m_ok && m_pos == m_in.size(); }

private:
    bool need(std::size_t n) noexcept {
        if (!m_ok || m_in.size() - m_pos < n) {
            m_ok = false;
            return false;
        }
        return true;
    }
    std::uint64_t getLe(int n) noexcept {
        if (!need(static_cast<std::size_t>(n))) {
            return 0;
        }
        std::uint64_t v = 0;
        for (int i = 0; i < n; ++i) {
            v |= static_cast<std::uint64_t>(m_in[m_pos + static_cast<std::size_t>(i)]) << (8 * i);
        }
        m_pos += static_cast<std::size_t>(n);
        return v;
    }

    std::span<const std::uint8_t> m_in;
    std::size_t m_pos{0};
    bool m_ok{true};
};

}  // namespace magcal::daemon
