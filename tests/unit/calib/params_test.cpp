// Parameter sets: the three forms, SET strings, packing.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "calib/calib.hpp"

namespace magcal::calib {
namespace {

TEST(Params, PaperGdAndMatrixFormsAgreeOnASample) {
    const Eigen::Vector3d g(0.84, 0.79, 0.81), b(35766.7, -5601.3, 1037.5);
    const Eigen::Vector3d raw(-20000.0, 12000.0, 30000.0);
    const Eigen::Vector3d paper = g.cwiseProduct(raw + b);               // eq. (1)
    const Eigen::Vector3d gd = g.cwiseProduct(raw) + g.cwiseProduct(b);  // eq. (2)
    const CalibrationParams m = fromPaper(g, b);
    EXPECT_TRUE(apply(m, raw).isApprox(paper, 1e-14));
    EXPECT_TRUE(apply(fromGd(g, g.cwiseProduct(b)), raw).isApprox(gd, 1e-12));
    auto pf = toPaper(m);
    ASSERT_TRUE(pf);
    EXPECT_TRUE(pf->g.isApprox(g));
    EXPECT_TRUE(pf->b_nT.isApprox(b));
    EXPECT_TRUE(pf->b_nn_nT.isApprox(g.cwiseProduct(b)));
}

TEST(Params, PaperFormOfANonDiagonalSetIsAnError) {
    CalibrationParams p;
    p.matrix(0, 1) = 0.01;
    auto pf = toPaper(p);
    ASSERT_FALSE(pf);
    EXPECT_NE(pf.error().message.find("M12"), std::string::npos);
}

TEST(Params, ParsePaperAndMatrixForms) {
    auto a = parseSet("g=0.84,0.79,0.81;b=35766.7,-5601.3,1037.5");
    ASSERT_TRUE(a) << a.error().message;
    EXPECT_DOUBLE_EQ(a->matrix(1, 1), 0.79);
    EXPECT_DOUBLE_EQ(a->offset_nT(0), -35766.7);
    auto b = parseSet(" M = 1,0.01,0, 0.01,1,0, 0,0,1 ; o = 10, -20, 30 ");
    ASSERT_TRUE(b) << b.error().message;
    EXPECT_DOUBLE_EQ(b->matrix(0, 1), 0.01);
    EXPECT_DOUBLE_EQ(b->offset_nT(2), 30.0);
}

TEST(Params, FormatParseRoundTripIsExact) {
    CalibrationParams p;
    p.matrix << 1.0123456789012345, 0.001, -0.002, 0.001, 0.987654321, 0.003, -0.002, 0.003, 1.1;
    p.offset_nT = Eigen::Vector3d(1234.56789, -0.1, 1e-7);
    auto back = parseSet(formatSet(p));
    ASSERT_TRUE(back);
    EXPECT_EQ(back->matrix, p.matrix);
    EXPECT_EQ(back->offset_nT, p.offset_nT);
    const CalibrationParams d = fromPaper(Eigen::Vector3d(0.8151, 0.8836, 0.8649),
                                          Eigen::Vector3d(34616.5, -5968.1, -133.0));
    const std::string s = formatSet(d, true);
    EXPECT_EQ(s.rfind("g=", 0), 0U) << s;
    auto back2 = parseSet(s);
    ASSERT_TRUE(back2);
    EXPECT_EQ(back2->matrix, d.matrix);
    EXPECT_EQ(back2->offset_nT, d.offset_nT);
}

struct BadSet {
    const char* text;
    const char* needle;
};

class ParseErrors : public ::testing::TestWithParam<BadSet> {};

TEST_P(ParseErrors, NameTheBadPart) {
    auto r = parseSet(GetParam().text);
    ASSERT_FALSE(r) << GetParam().text;
    EXPECT_EQ(r.error().code, ErrorCode::INVALID_ARGUMENT);
    EXPECT_NE(r.error().message.find(GetParam().needle), std::string::npos)
        << "message: " << r.error().message;
}

INSTANTIATE_TEST_SUITE_P(Sets, ParseErrors,
                         ::testing::Values(BadSet{"", "empty SET"},
                                           BadSet{"g=1,1;b=0,0,0", "'g' has 2 values"},
                                           BadSet{"g=1,x,1;b=0,0,0", "value 2 'x'"},
                                           BadSet{"g=1,1,1;b=0,0,nan", "value 3 'nan'"},
                                           BadSet{"g=1,1,1", "missing 'b='"},
                                           BadSet{"g=1,1,1;q=1", "unknown key 'q'"},
                                           BadSet{"g=1,1,1;b=0,0,0;o=1,2,3", "mixes"},
                                           BadSet{"M=1,0,0,0,1,0,0,0;o=0,0,0", "'M' has 8 values"},
                                           BadSet{"M=1,0,0,0,0,0,0,0,1;o=0,0,0", "singular"},
                                           BadSet{"g=1,1,1;g=1,1,1;b=0,0,0", "given twice"},
                                           BadSet{"g 1,1,1", "has no '='"}));

TEST(Params, PackUnpackFollowsTheNamedOrder) {
    const ModelSpec spec{ModelKind::SYM, 2};
    EXPECT_EQ(paramCount(spec), 15);
    const auto names = paramNames(spec);
    ASSERT_EQ(names.size(), 15U);
    EXPECT_EQ(names[3], "M12");
    EXPECT_EQ(names[6], "o_x");
    EXPECT_EQ(names[14], "c1_z");
    CalibrationParams p;
    p.matrix << 1.1, 0.1, 0.2, 0.1, 0.9, 0.3, 0.2, 0.3, 1.05;
    p.offset_nT = Eigen::Vector3d(1, 2, 3);
    p.hk_nT_per_unit.col(1) = Eigen::Vector3d(7, 8, 9);
    p.hkCount = 2;
    const ParamVec t = pack(p, spec);
    EXPECT_DOUBLE_EQ(t(4), 0.2);
    EXPECT_DOUBLE_EQ(t(13), 8.0);
    CalibrationParams q;
    unpack(t, spec, q);
    EXPECT_EQ(q.matrix, p.matrix);
    EXPECT_EQ(q.hk_nT_per_unit, p.hk_nT_per_unit);
    EXPECT_EQ(paramCount(ModelSpec{ModelKind::BIAS, 0}), 3);
    EXPECT_EQ(paramCount(ModelSpec{ModelKind::DIAG, 0}), 6);
    // diag projection drops off-diagonal terms.
    const CalibrationParams d = project(p, ModelSpec{ModelKind::DIAG, 0});
    EXPECT_EQ(d.matrix(0, 1), 0.0);
    EXPECT_EQ(d.matrix(2, 2), 1.05);
}

TEST(Params, HousekeepingTermsEnterTheBias) {
    CalibrationParams p;
    p.hkCount = 1;
    p.hk_nT_per_unit.col(0) = Eigen::Vector3d(100.0, 0.0, -50.0);
    Observation o;
    o.field_S_nT = {1000.0, 0.0, 0.0};
    o.hk[0] = 2.0;
    o.hkCount = 1;
    EXPECT_TRUE(apply(p, o).isApprox(Eigen::Vector3d(800.0, 0.0, 100.0)));
}

}  // namespace
}  // namespace magcal::calib
