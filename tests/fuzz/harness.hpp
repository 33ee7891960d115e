#pragma once
/// @file harness.hpp
/// @brief Shared pieces of the fuzz harnesses: the libFuzzer entry point's signature, a check
/// that aborts (so libFuzzer and the regression driver both report it), and a reader that
/// splits the input into the harness's choices and its payload.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include <unistd.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

/// An invariant of the code under test: on violation print where and why, then abort (a crash
/// for libFuzzer, a failed regression test for the suite).
#define FUZZ_CHECK(cond, what)                                                                    \
    do {                                                                                          \
        if (!(cond)) {                                                                            \
            std::fprintf(stderr, "%s:%d: FUZZ_CHECK(%s) failed: %s\n", __FILE__, __LINE__, #cond, \
                         std::string(what).c_str());                                              \
            std::abort();                                                                         \
        }                                                                                         \
    } while (0)

namespace magcal::fuzz {

/// Takes the harness's option bytes from the front of the input; the rest is the payload.
/// Past the end every read returns 0, so any input (even empty) is valid.
class Input {
public:
    Input(const std::uint8_t* data, std::size_t size) noexcept : m_data(data), m_size(size) {}

    std::uint8_t byte() noexcept { return m_pos < m_size ? m_data[m_pos++] : 0; }
    std::uint32_t u32() noexcept {
        std::uint32_t v = 0;
        for (int i = 0; i < 4; ++i) {
            v |= static_cast<std::uint32_t>(byte()) << (8 * i);
        }
        return v;
    }
    /// Up to `n` bytes as text.
    std::string_view text(std::size_t n) noexcept {
        const std::size_t k = n < m_size - m_pos ? n : m_size - m_pos;
        const std::string_view s(reinterpret_cast<const char*>(m_data + m_pos), k);
        m_pos += k;
        return s;
    }
    /// Everything not consumed yet.
    std::string_view rest() noexcept { return text(m_size - m_pos); }
    std::size_t remaining() const noexcept { return m_size - m_pos; }

private:
    const std::uint8_t* m_data;
    std::size_t m_size;
    std::size_t m_pos{0};
};

/// An error message must say something: a non-empty text naming the input.
inline bool namesSource(std::string_view message, std::string_view source) {
    return !message.empty() && message.find(source) != std::string_view::npos;
}

/// A private scratch directory for harnesses that must go through files (the model loader
/// reads paths): /tmp/magcal-fuzz-PID, created once, removed at exit.
inline const std::filesystem::path& scratchDir() {
    static const std::filesystem::path dir = [] {
        std::filesystem::path p =
            std::filesystem::temp_directory_path() / ("magcal-fuzz-" + std::to_string(::getpid()));
        std::filesystem::create_directories(p);
        std::atexit([] {
            std::error_code ec;
            std::filesystem::remove_all(scratchDir(), ec);
        });
        return p;
    }();
    return dir;
}

/// Writes `bytes` to `path` (truncating); aborts when the scratch directory is unusable.
inline void writeFile(const std::filesystem::path& path, std::string_view bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    FUZZ_CHECK(out.good(), "cannot write " + path.string());
}

}  // namespace magcal::fuzz
