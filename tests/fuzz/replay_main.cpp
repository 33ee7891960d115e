/// @file replay_main.cpp
/// @brief The regression driver of a fuzz harness for the normal (gcc) test build: feeds every
/// file of the given directories (the seed corpus, the regression inputs of past findings)
/// through LLVMFuzzerTestOneInput, the same entry point libFuzzer calls. Deterministic and fast;
/// a crash, a sanitizer report or a failed FUZZ_CHECK fails the test, and an input that runs
/// longer than the per-input limit aborts it (a hang is a finding too).
///
/// Usage: fuzz_NAME_replay [--optional] DIR_OR_FILE ... — each path must exist and hold at least
/// one input, except after --optional (a regression directory may not exist yet).

#include <unistd.h>
#include <csignal>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "harness.hpp"

namespace {

constexpr unsigned PER_INPUT_LIMIT_S = 20;
const char* g_current = "";

void onAlarm(int) {
    const char msg[] = "fuzz replay: input ran longer than the per-input limit (hang): ";
    (void)!::write(STDERR_FILENO, msg, sizeof msg - 1);
    (void)!::write(STDERR_FILENO, g_current, std::strlen(g_current));
    (void)!::write(STDERR_FILENO, "\n", 1);
    std::abort();
}

}  // namespace

int main(int argc, char** argv) {
    namespace fs = std::filesystem;
    std::signal(SIGALRM, onAlarm);
    bool optional = false;
    std::size_t total = 0;
    for (int a = 1; a < argc; ++a) {
        const std::string arg = argv[a];
        if (arg == "--optional") {
            optional = true;
            continue;
        }
        std::vector<fs::path> files;
        std::error_code ec;
        if (fs::is_directory(arg, ec)) {
            for (const auto& e : fs::directory_iterator(arg)) {
                if (e.is_regular_file() && e.path().filename().string().front() != '.') {
                    files.push_back(e.path());
                }
            }
            std::sort(files.begin(), files.end());
        } else if (fs::is_regular_file(arg, ec)) {
            files.emplace_back(arg);
        }
        if (files.empty()) {
            if (optional) {
                std::printf("fuzz replay: %s: no inputs (none recorded yet)\n", arg.c_str());
                continue;
            }
            std::fprintf(stderr, "fuzz replay: %s: no inputs (a seed corpus must not be empty)\n",
                         arg.c_str());
            return 1;
        }
        for (const auto& f : files) {
            std::ifstream in(f, std::ios::binary);
            const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                          std::istreambuf_iterator<char>());
            const std::string name = f.string();
            g_current = name.c_str();
            ::alarm(PER_INPUT_LIMIT_S);
            LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()),
                                   bytes.size());
            ::alarm(0);
        }
        std::printf("fuzz replay: %s: %zu inputs ok\n", arg.c_str(), files.size());
        total += files.size();
    }
    std::printf("fuzz replay: %zu inputs, no crash, hang or failed check\n", total);
    return total > 0 ? 0 : 1;
}
