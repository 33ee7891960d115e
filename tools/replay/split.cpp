/// @file split.cpp
/// @brief `--split`: parsing, and the assignment of the accepted samples to train, validation
/// and test (random, by date, by whole orbits, by time order).

#include "replay/split.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <random>
#include <string_view>

#include "core/time.hpp"
#include "replay/options.hpp"

namespace magcal::replay {

namespace {

/// Reads `seed=N` into `s.seed`. @return false when `item` is not a seed item
Result<bool> seedItem(std::string_view item, const std::string& what, SplitSpec& s) {
    if (item.substr(0, 5) != "seed=") {
        return false;
    }
    auto v = parseNumber(item.substr(5), what + " seed");
    if (!v || *v < 0) {
        return fail(ErrorCode::INVALID_ARGUMENT, what + ": bad seed");
    }
    s.seed = static_cast<std::uint64_t>(*v);
    return true;
}

Result<SplitSpec> parseDateSplit(SplitSpec s, const std::vector<std::string_view>& parts,
                                 const std::string& what) {
    s.kind = SplitSpec::Kind::DATE;
    if (parts.empty() || parts[0].size() != 10) {
        return fail(ErrorCode::INVALID_ARGUMENT, what + ": the date must be YYYY-MM-DD");
    }
    auto t = time::parseIso8601(std::string(parts[0]) + "T00:00:00Z");
    if (!t) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    what + ": bad date '" + std::string(parts[0]) + "'");
    }
    s.date_unix_s = *t;
    s.b = 0.1;  // the paper: 675 train, 75 validation before the date
    for (std::size_t i = 1; i < parts.size(); ++i) {
        if (parts[i].substr(0, 4) == "val=") {
            auto v = parseNumber(parts[i].substr(4), what + " val");
            if (!v) {
                return tl::unexpected(v.error());
            }
            if (!(*v >= 0.0 && *v < 1.0)) {
                return fail(ErrorCode::INVALID_ARGUMENT, what + ": val must be in [0, 1)");
            }
            s.b = *v;
            continue;
        }
        auto seed = seedItem(parts[i], what, s);
        if (!seed) {
            return tl::unexpected(seed.error());
        }
        if (!*seed) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        what + ": unknown item '" + std::string(parts[i]) + "'");
        }
    }
    return s;
}

/// random, orbit and time: three shares TRAIN,VAL,TEST (random also takes seed=N).
Result<SplitSpec> parseShares(SplitSpec s, const std::vector<std::string_view>& parts,
                              const std::string& what) {
    std::vector<double> f;
    for (const auto& p : parts) {
        if (s.kind != SplitSpec::Kind::TIME) {
            // orbit has always taken (and ignored) a seed item; time has nothing to seed
            auto seed = seedItem(p, what, s);
            if (!seed) {
                return tl::unexpected(seed.error());
            }
            if (*seed) {
                continue;
            }
        }
        auto v = parseNumber(p, what);
        if (!v) {
            return tl::unexpected(v.error());
        }
        if (*v < 0) {
            return fail(ErrorCode::INVALID_ARGUMENT, what + ": negative share");
        }
        f.push_back(*v);
    }
    if (f.size() != 3) {
        return fail(ErrorCode::INVALID_ARGUMENT, what + ": needs three shares TRAIN,VAL,TEST");
    }
    const double sum = f[0] + f[1] + f[2];
    if (!(sum > 0.0) || f[0] <= 0.0) {
        return fail(ErrorCode::INVALID_ARGUMENT, what + ": the train share must be positive");
    }
    // orbit: fractions when they add up to 1, otherwise whole-orbit counts.
    s.orbitCounts = s.kind == SplitSpec::Kind::ORBIT && std::abs(sum - 1.0) > 1e-9;
    if (!s.orbitCounts) {
        s.a = f[0] / sum;
        s.b = f[1] / sum;
        s.c = f[2] / sum;
    } else {
        s.a = f[0];
        s.b = f[1];
        s.c = f[2];
    }
    return s;
}

/// Shuffles `order` (indices of accepted samples) with `seed` and gives its first
/// round(fa/tot·n) to train and the next round(fb/tot·n) to validation; the rest to test
/// (withTest) or to validation.
void assignRandom(std::vector<std::size_t> order, double fa, double fb, std::uint64_t seed,
                  bool withTest, std::vector<std::uint8_t>& part) {
    std::mt19937_64 rng(seed);
    std::shuffle(order.begin(), order.end(), rng);
    const double tot = withTest ? 1.0 : fa + fb;
    const auto nTrain =
        static_cast<std::size_t>(std::llround(fa / tot * static_cast<double>(order.size())));
    const auto nVal =
        static_cast<std::size_t>(std::llround(fb / tot * static_cast<double>(order.size())));
    for (std::size_t k = 0; k < order.size(); ++k) {
        part[order[k]] = k < nTrain ? TRAIN : (k < nTrain + nVal ? VAL : (withTest ? TEST : VAL));
    }
}

/// Whole orbits in time order: an orbit starts at each ascending equator crossing.
void assignOrbits(const SplitSpec& spec, std::span<const std::size_t> acceptedRow,
                  std::span<const double> lat, std::vector<std::uint8_t>& part) {
    const std::size_t n = acceptedRow.size();
    std::vector<std::uint32_t> orbit(n, 0);
    std::uint32_t cur = 0;
    for (std::size_t k = 1; k < n; ++k) {
        if (lat[acceptedRow[k - 1]] < 0.0 && lat[acceptedRow[k]] >= 0.0) {
            ++cur;
        }
        orbit[k] = cur;
    }
    // A leading partial orbit of under half an orbit (a file that starts just south of an
    // ascending crossing: one sample, say) joins the first whole one.
    if (cur >= 2) {
        const auto first =
            static_cast<std::size_t>(std::count(orbit.begin(), orbit.end(), std::uint32_t{0}));
        const auto second =
            static_cast<std::size_t>(std::count(orbit.begin(), orbit.end(), std::uint32_t{1}));
        if (2 * first < second) {
            for (auto& o : orbit) {
                o = o == 0 ? 0 : o - 1;
            }
            --cur;
        }
    }
    const double total = static_cast<double>(cur) + 1.0;
    double nA = spec.a, nB = spec.b;
    if (!spec.orbitCounts) {
        nA = std::round(spec.a * total);
        nB = std::round(spec.b * total);
    }
    for (std::size_t k = 0; k < n; ++k) {
        const double o = orbit[k];
        part[k] = o < nA ? TRAIN : (o < nA + nB ? VAL : TEST);
        if (spec.orbitCounts && o >= nA + nB + spec.c) {
            part[k] = UNUSED;  // beyond the requested orbits
        }
    }
}

/// Fractions of the accepted samples in time order: the first round(a·n) train, the next
/// round(b·n) validation, the rest test. No shuffle: validation and test lie after training,
/// as they would for a set learned on orbit and used afterwards.
void assignTimeOrder(const SplitSpec& spec, std::vector<std::uint8_t>& part) {
    const std::size_t n = part.size();
    const auto nTrain = static_cast<std::size_t>(std::llround(spec.a * static_cast<double>(n)));
    const auto nVal =
        std::min(n - std::min(n, nTrain),
                 static_cast<std::size_t>(std::llround(spec.b * static_cast<double>(n))));
    for (std::size_t k = 0; k < n; ++k) {
        part[k] = k < nTrain ? TRAIN : (k < nTrain + nVal ? VAL : TEST);
    }
}

}  // namespace

const char* toString(SplitSpec::Kind kind) noexcept {
    switch (kind) {
        case SplitSpec::Kind::RANDOM:
            return "random";
        case SplitSpec::Kind::DATE:
            return "date";
        case SplitSpec::Kind::ORBIT:
            return "orbit";
        case SplitSpec::Kind::TIME:
            return "time";
    }
    return "?";
}

Result<SplitSpec> parseSplit(const std::string& text) {
    SplitSpec s;
    s.text = text;
    const std::size_t colon = text.find(':');
    if (colon == std::string::npos) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "--split '" + text +
                        "': expected date:YYYY-MM-DD[,val=F], "
                        "random:TRAIN,VAL,TEST[,seed=N], orbit:TRAIN,VAL,TEST or "
                        "time:TRAIN,VAL,TEST");
    }
    const std::string kind = text.substr(0, colon);
    const auto parts = splitList(std::string_view(text).substr(colon + 1), ',');
    const std::string what = "--split '" + text + "'";
    if (kind == "date") {
        return parseDateSplit(s, parts, what);
    }
    if (kind == "random") {
        s.kind = SplitSpec::Kind::RANDOM;
    } else if (kind == "orbit") {
        s.kind = SplitSpec::Kind::ORBIT;
    } else if (kind == "time") {
        s.kind = SplitSpec::Kind::TIME;
    } else {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    what + ": unknown kind '" + kind + "' (date, random, orbit or time)");
    }
    return parseShares(s, parts, what);
}

std::vector<std::uint8_t> assignParts(const SplitSpec& spec, std::span<const Row> data,
                                      std::span<const std::size_t> acceptedRow,
                                      std::span<const double> lat) {
    const std::size_t n = acceptedRow.size();
    std::vector<std::uint8_t> part(n, TRAIN);
    switch (spec.kind) {
        case SplitSpec::Kind::RANDOM: {
            std::vector<std::size_t> all(n);
            std::iota(all.begin(), all.end(), std::size_t{0});
            assignRandom(std::move(all), spec.a, spec.b, spec.seed, true, part);
            break;
        }
        case SplitSpec::Kind::DATE: {
            std::vector<std::size_t> before;
            for (std::size_t k = 0; k < n; ++k) {
                if (data[acceptedRow[k]].t_unix_s < spec.date_unix_s) {
                    before.push_back(k);
                } else {
                    part[k] = TEST;
                }
            }
            assignRandom(std::move(before), 1.0 - spec.b, spec.b, spec.seed, false, part);
            break;
        }
        case SplitSpec::Kind::ORBIT:
            assignOrbits(spec, acceptedRow, lat, part);
            break;
        case SplitSpec::Kind::TIME:
            assignTimeOrder(spec, part);
            break;
    }
    return part;
}

Result<void> applySplit(const SplitSpec& split, const calib::ModelSpec& spec,
                        std::span<const std::size_t> acceptedRow, std::span<const double> lat,
                        ReplayResult& res) {
    res.splitKind = toString(split.kind);
    const std::vector<std::uint8_t> part = assignParts(split, res.data, acceptedRow, lat);
    const std::size_t n = acceptedRow.size();
    std::array<std::size_t, 4> count{};
    for (std::uint8_t p : part) {
        ++count[p];
    }
    res.trainValRows.reserve(count[TRAIN] + count[VAL]);
    res.testRows.reserve(count[TEST]);
    for (std::size_t k = 0; k < n; ++k) {
        if (part[k] == TRAIN) {
            res.trainValRows.push_back(acceptedRow[k]);
        }
    }
    res.trainCount = res.trainValRows.size();
    for (std::size_t k = 0; k < n; ++k) {
        if (part[k] == VAL) {
            res.trainValRows.push_back(acceptedRow[k]);
        } else if (part[k] == TEST) {
            res.testRows.push_back(acceptedRow[k]);
        }
    }
    if (res.trainCount < static_cast<std::size_t>(calib::paramCount(spec)) + 1) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    res.options.file.string() + ": the split '" + res.options.split + "' leaves " +
                        std::to_string(res.trainCount) + " training samples, too few for " +
                        std::to_string(calib::paramCount(spec)) + " parameters");
    }
    if (res.testRows.empty() && split.kind == SplitSpec::Kind::DATE) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "--split '" + res.options.split + "': every accepted sample of " +
                        res.options.file.string() +
                        " is before the date, so the test set would be empty");
    }
    if (res.testRows.empty()) {
        res.warnings.push_back("the test split is empty: Table 2 uses no data");
    }
    return {};
}

}  // namespace magcal::replay
