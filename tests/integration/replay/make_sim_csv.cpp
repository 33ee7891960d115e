// replay_make_sim_csv SCENARIO OUT.csv [ORBITS] [SAMPLE_INTERVAL_S]: a simulated telemetry file
// for manual replays and the 1M-sample benchmark input (not a test; never run by ctest).
#include <cstdio>
#include <cstdlib>
#include <string>

#include "sim_csv.hpp"

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s SCENARIO OUT.csv [ORBITS] [SAMPLE_INTERVAL_S]\n", argv[0]);
        return 2;
    }
    auto sc = magcal::replay_test::loadScenario(argv[1]);
    if (!sc) {
        std::fprintf(stderr, "%s\n", sc.error().message.c_str());
        return 1;
    }
    if (argc > 3) {
        sc->orbits = std::atof(argv[3]);
        sc->duration_s = 0.0;
    }
    if (argc > 4) {
        sc->sampleInterval_s = std::atof(argv[4]);
    }
    auto r = magcal::replay_test::writeSimCsv(*sc, argv[2]);
    if (!r) {
        std::fprintf(stderr, "%s\n", r.error().message.c_str());
        return 1;
    }
    const auto& t = r->truth;
    std::printf(
        "%llu rows; truth M=%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f;o=%.3f,%.3f,%.3f\n",
        static_cast<unsigned long long>(r->rows), t.matrix(0, 0), t.matrix(0, 1), t.matrix(0, 2),
        t.matrix(1, 0), t.matrix(1, 1), t.matrix(1, 2), t.matrix(2, 0), t.matrix(2, 1),
        t.matrix(2, 2), t.offset_nT.x(), t.offset_nT.y(), t.offset_nT.z());
    return 0;
}
