// SPDX-License-Identifier: Apache-2.0
// SET files of `magcal command load/compare` (tools/magcal/param_set_file.cpp): the replay
// report, `magcal params --json` (object and array), a bare ParamSet, a SET-string text file,
// and the messages of the refusals (they must name the file and the bad key or value).
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "param_set_file.hpp"

namespace magcal::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

fs::path writeFile(const std::string& name, const std::string& text) {
    const fs::path dir = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "param-set-file";
    fs::create_directories(dir);
    const fs::path p = dir / name;
    std::ofstream(p) << text;
    return p;
}

/// A replay report as tools/replay/report.cpp writes it (two sets, one with a hk term).
const char* REPLAY = R"({
  "input": {"file": "t.csv", "rows": 10, "accepted": 9},
  "sets": [
    {"name": "existing", "model": "diag", "origin": "existing",
     "params": {"matrix": [0.84,0,0, 0,0.79,0, 0,0,0.81], "offset_nT": [-35766.7, 5601.3, -1037.5],
                "paper": {"g": [0.84,0.79,0.81], "b_nT": [35766.7,-5601.3,1037.5]}}},
    {"name": "nlls", "model": "sym", "origin": "fit",
     "params": {"matrix": [1.02,0.01,0, 0.01,0.99,0, 0,0,1.03], "offset_nT": [-1850, 920, 3140],
                "hk_nT_per_unit": {"payload_current_a": [420, -260, 610], "temp_c": [0, 0, 0]}}}
  ]})";

TEST(ParamSetFile, ReplayReportSetsAreChosenByName) {
    const auto p = writeFile("replay.json", REPLAY);
    auto nlls = loadParamSetFile(p.string() + "#nlls", std::nullopt);
    ASSERT_TRUE(nlls) << nlls.error().message;
    EXPECT_EQ(nlls->model, magcal_MODEL_SYM);
    EXPECT_DOUBLE_EQ(nlls->matrix[1], 0.01);
    EXPECT_DOUBLE_EQ(nlls->offset_S_nT[2], 3140.0);
    // payload_current_a maps to the daemon's channel; the all-zero temp_c term is dropped.
    EXPECT_EQ(nlls->hk_channel[0], magcal_HK_CHANNEL_PAYLOAD_CURRENT_A);
    EXPECT_DOUBLE_EQ(nlls->hk_coeff_S_nT_per_unit[2], 610.0);
    EXPECT_EQ(nlls->hk_channel[1], magcal_HK_CHANNEL_NONE);

    auto existing = loadParamSetFile(p.string() + "#existing", std::nullopt);
    ASSERT_TRUE(existing);
    EXPECT_EQ(existing->model, magcal_MODEL_DIAG);
    EXPECT_DOUBLE_EQ(existing->matrix[4], 0.79);
    EXPECT_DOUBLE_EQ(existing->offset_S_nT[0], -35766.7);

    // Without a name, two sets are ambiguous: the message lists them.
    auto none = loadParamSetFile(p.string(), std::nullopt);
    ASSERT_FALSE(none);
    EXPECT_NE(none.error().message.find("existing, nlls"), std::string::npos)
        << none.error().message;
    auto wrong = loadParamSetFile(p.string() + "#sgd", std::nullopt);
    ASSERT_FALSE(wrong);
    EXPECT_NE(wrong.error().message.find("no set named 'sgd'"), std::string::npos);
}

TEST(ParamSetFile, ParamsJsonObjectArrayAndBareSet) {
    const std::string set =
        R"({"model": "sym", "matrix": [1,0,0, 0,1,0, 0,0,1.1], "offset_S_nT": [1,2,3],
            "hk": [{"channel": "temperature-c", "coeff_S_nT_per_unit": [5,6,7]}]})";
    const auto one =
        writeFile("params.json", R"({"sensor_id": 3, "version": 9, "set": )" + set + "}");
    auto a = loadParamSetFile(one.string(), std::nullopt);
    ASSERT_TRUE(a) << a.error().message;
    EXPECT_DOUBLE_EQ(a->matrix[8], 1.1);
    EXPECT_EQ(a->hk_channel[0], magcal_HK_CHANNEL_TEMPERATURE_C);
    EXPECT_DOUBLE_EQ(a->hk_coeff_S_nT_per_unit[1], 6.0);
    EXPECT_FALSE(loadParamSetFile(one.string() + "#4", std::nullopt));

    const auto many =
        writeFile("params-array.json", R"([{"sensor_id": 0, "set": {"model": "bias", "matrix":
            [1,0,0,0,1,0,0,0,1], "offset_S_nT": [10,20,30]}}, {"sensor_id": 3, "set": )" +
                                           set + "}]");
    auto s3 = loadParamSetFile(many.string(), 3U);
    ASSERT_TRUE(s3) << s3.error().message;
    EXPECT_DOUBLE_EQ(s3->offset_S_nT[2], 3.0);
    auto s0 = loadParamSetFile(many.string() + "#0", 3U);  // the selector beats --sensor
    ASSERT_TRUE(s0);
    EXPECT_EQ(s0->model, magcal_MODEL_BIAS);
    auto ambiguous = loadParamSetFile(many.string(), std::nullopt);
    ASSERT_FALSE(ambiguous);
    EXPECT_NE(ambiguous.error().message.find("--sensor"), std::string::npos);
    EXPECT_FALSE(loadParamSetFile(many.string(), 7U));

    auto bare = paramSetFromJson(json::parse(set), "", std::nullopt, "x");
    ASSERT_TRUE(bare);
    EXPECT_DOUBLE_EQ(bare->offset_S_nT[0], 1.0);
}

TEST(ParamSetFile, TextFileWithASetString) {
    const auto p = writeFile("existing.set", "  g=0.84,0.79,0.81;b=35766.7,-5601.3,1037.5\n");
    auto s = loadParamSetFile(p.string(), std::nullopt);
    ASSERT_TRUE(s) << s.error().message;
    EXPECT_EQ(s->model, magcal_MODEL_DIAG);
    EXPECT_DOUBLE_EQ(s->offset_S_nT[1], 5601.3);
}

TEST(ParamSetFile, RefusalsNameTheFileAndTheBadValue) {
    const auto shortMatrix =
        writeFile("short.json", R"({"model": "diag", "matrix": [1,1,1], "offset_S_nT": [0,0,0]})");
    auto r = loadParamSetFile(shortMatrix.string(), std::nullopt);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("short.json: matrix must be an array of 9"), std::string::npos)
        << r.error().message;

    const auto badModel =
        writeFile("model.json",
                  R"({"model": "affine", "matrix": [1,0,0,0,1,0,0,0,1], "offset_S_nT": [0,0,0]})");
    r = loadParamSetFile(badModel.string(), std::nullopt);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("'affine'"), std::string::npos) << r.error().message;

    const auto nonFinite = writeFile("null.json", R"({"sets": [{"name": "x", "model": "diag",
        "params": {"matrix": [1,0,0,0,1,0,0,0,1], "offset_nT": [0, null, 0]}}]})");
    r = loadParamSetFile(nonFinite.string(), std::nullopt);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("sets[0].params.offset_nT[1] = null"), std::string::npos)
        << r.error().message;

    const auto hk = writeFile("hk.json", R"({"sets": [{"name": "x", "model": "diag", "params":
        {"matrix": [1,0,0,0,1,0,0,0,1], "offset_nT": [0,0,0], "hk_nT_per_unit": {"hk_wheel": [1,2,3]}}}]})");
    r = loadParamSetFile(hk.string(), std::nullopt);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("'hk_wheel'"), std::string::npos) << r.error().message;

    const auto broken = writeFile("broken.json", "{\"sets\": [");
    r = loadParamSetFile(broken.string(), std::nullopt);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("not valid JSON"), std::string::npos);

    r = loadParamSetFile("/nonexistent/set.json", std::nullopt);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("neither a SET string"), std::string::npos);

    const auto garbage = writeFile("garbage.set", "g=1,1;b=0,0,0\n");
    r = loadParamSetFile(garbage.string(), std::nullopt);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("garbage.set: "), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace magcal::cli
