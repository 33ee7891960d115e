// The per-sample path allocates nothing: a counting global operator new proves it, including
// cache refreshes, anchor evaluations and the fault (error) path.
#include <cstdlib>
#include <limits>
#include <new>

#include <gtest/gtest.h>

#include "counting_allocator.hpp"

#include "core/time.hpp"
#include "geo/geodetic.hpp"
#include "geo/transformer.hpp"

namespace {

using magcal::geo::FrameTransformer;
using magcal::geo::PositionFrame;
using magcal::geo::PosVel;

TEST(PerSamplePath, AllocatesNothingIncludingRefreshesAndFaults) {
    FrameTransformer sut;
    const double t0 = 1797206400.0;
    const Eigen::Vector3d r(6878e3, 10e3, -20e3);
    const Eigen::Vector3d bad(std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0);
    double sink = 0.0;
    std::size_t hotPathAllocations = 0;
    {
        const magcal::test::AllocationScope scope;
        for (int i = 0; i < 20000; ++i) {  // 20000 samples at 1 Hz: 334 refreshes, 6 anchors
            const double t = t0 + static_cast<double>(i);
            for (auto f : {PositionFrame::GCRS, PositionFrame::EME2000, PositionFrame::TEME,
                           PositionFrame::ITRS}) {
                auto itrs = sut.toItrs(f, t, r);
                auto pv = sut.toItrs(f, t, PosVel{r, r * 1e-3});
                auto geod = sut.toGeodetic(f, t, r);
                auto back = sut.fromItrs(f, t, r);
                auto fault = sut.toItrs(f, t, bad);
                sink += itrs ? itrs->x() : 0.0;
                sink += pv ? pv->vel_m_s.y() : 0.0;
                sink += geod ? geod->lat_deg : 0.0;
                sink += back ? back->z() : 0.0;
                sink += fault ? 1.0 : 0.0;
            }
            auto year = magcal::time::decimalYear(t);
            auto tt = magcal::time::utcToTt(t);
            auto ned = magcal::geo::dcmItrsNed({45.0, 10.0, 400e3});
            sink += year.value_or(0.0) + tt->jd2 + ned(0, 0);
        }
        auto late = sut.toItrs(PositionFrame::GCRS, 1.9e9, r);  // after the leap table: a fault
        sink += late ? 1.0 : 0.0;
        hotPathAllocations = scope.allocations();
    }
    EXPECT_EQ(hotPathAllocations, 0U);
    EXPECT_GT(sut.refreshCount(), 300U);
    EXPECT_NE(sink, 0.0);

    // The counter itself works: building a message (off the hot path) does allocate.
    std::size_t messageAllocations = 0;
    magcal::Error e;
    {
        const magcal::test::AllocationScope scope;
        e = magcal::geo::describe(magcal::geo::FrameFault::NON_FINITE_POSITION, PositionFrame::GCRS,
                                  t0, bad);
        messageAllocations = scope.allocations();
    }
    EXPECT_GT(messageAllocations, 0U);
    EXPECT_FALSE(e.message.empty());
}

}  // namespace
