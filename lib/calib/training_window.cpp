#include "calib/training_window.hpp"

#include <algorithm>
#include <cmath>

#include "calib/params.hpp"

namespace magcal::calib {

namespace {

bool finite(const Observation& o) noexcept {
    bool ok = std::isfinite(o.refMagnitude_nT) && std::isfinite(o.refSigma_nT) &&
              std::isfinite(o.sensorSigma_nT) && std::isfinite(o.t_unix_s);
    for (double v : o.field_S_nT) {
        ok = ok && std::isfinite(v);
    }
    for (std::size_t k = 0; k < o.hkCount && k < o.hk.size(); ++k) {
        ok = ok && std::isfinite(o.hk[k]);
    }
    return ok;
}

}  // namespace

TrainingWindow::TrainingWindow(std::size_t capacity) : m_ring(std::max<std::size_t>(1, capacity)) {}

bool TrainingWindow::add(const Observation& obs) noexcept {
    if (!finite(obs)) {
        return false;
    }
    m_ring[m_head] = obs;
    m_head = (m_head + 1) % m_ring.size();
    m_size = std::min(m_size + 1, m_ring.size());
    ++m_added;
    return true;
}

double TrainingWindow::oldest_unix_s() const noexcept {
    if (m_size == 0) {
        return 0.0;
    }
    return m_ring[(m_head + m_ring.size() - m_size) % m_ring.size()].t_unix_s;
}

double TrainingWindow::newest_unix_s() const noexcept {
    if (m_size == 0) {
        return 0.0;
    }
    return m_ring[(m_head + m_ring.size() - 1) % m_ring.size()].t_unix_s;
}

void TrainingWindow::ordered(std::vector<Observation>& out) const {
    out.clear();
    out.reserve(m_size);
    const std::size_t start = (m_head + m_ring.size() - m_size) % m_ring.size();
    for (std::size_t i = 0; i < m_size; ++i) {
        out.push_back(m_ring[(start + i) % m_ring.size()]);
    }
}

FitReport TrainingWindow::report(ModelSpec spec, const CalibrationParams& params,
                                 const std::string& method, int iterations, std::uint64_t steps,
                                 SigmaMode mode) const {
    const auto p = static_cast<std::size_t>(paramCount(spec));
    if (m_size < p + 1) {
        FitReport rep;
        rep.method = method;
        rep.model = spec;
        rep.params = params;
        rep.iterations = iterations;
        rep.steps = steps;
        rep.reason = "σ unknown: " + std::to_string(m_size) + " trained samples kept, " +
                     std::to_string(p + 1) + " needed";
        return rep;
    }
    std::vector<Observation> rows;
    ordered(rows);
    DataSplit split;
    split.train = rows;
    return reportAt(split, spec, params, method, iterations, steps, mode);
}

}  // namespace magcal::calib
