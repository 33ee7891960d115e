// SPDX-License-Identifier: MIT
#include "sim/truth_field.hpp"

#include "core/time.hpp"
#include "field/model_catalogue.hpp"

namespace magcal::sim {

namespace {
constexpr field::ExtrapolationPolicy TRUTH_POLICY{true, true};

bool evaluate(const field::ReferenceField& model, double t_unix_s, const geo::GeodeticPoint& p,
              Eigen::Vector3d& out) noexcept {
    const auto year = time::decimalYear(t_unix_s);
    if (!year) {
        return false;
    }
    field::FieldSample s;
    if (model.at(field::FieldQuery{*year, p}, s, TRUTH_POLICY) != field::FieldStatus::OK) {
        return false;
    }
    out = Eigen::Vector3d(s.field_itrs_nT[0], s.field_itrs_nT[1], s.field_itrs_nT[2]);
    return true;
}
}  // namespace

ModelField::ModelField(field::ReferenceField model) noexcept : m_model(std::move(model)) {}

bool ModelField::fieldItrs(double t_unix_s, const geo::GeodeticPoint& point,
                           const Eigen::Vector3d& /*pos_itrs_m*/,
                           Eigen::Vector3d& field_itrs_nT) const noexcept {
    return evaluate(m_model, t_unix_s, point, field_itrs_nT);
}

DifferenceField::DifferenceField(field::ReferenceField high, field::ReferenceField base) noexcept
    : m_high(std::move(high)), m_base(std::move(base)) {}

bool DifferenceField::fieldItrs(double t_unix_s, const geo::GeodeticPoint& point,
                                const Eigen::Vector3d& /*pos_itrs_m*/,
                                Eigen::Vector3d& field_itrs_nT) const noexcept {
    Eigen::Vector3d h;
    Eigen::Vector3d b;
    if (!evaluate(m_high, t_unix_s, point, h) || !evaluate(m_base, t_unix_s, point, b)) {
        return false;
    }
    field_itrs_nT = h - b;
    return true;
}

Result<TruthFields> loadTruthFields(const FieldSpec& spec,
                                    std::span<const std::filesystem::path> dirs) {
    TruthFields out;
    if (spec.truthModel == "dipole") {
        out.main =
            std::make_unique<DipoleField>(spec.poleLat_deg, spec.poleLon_deg, spec.dipoleB0_nT);
    } else {
        auto m = field::loadModel(spec.truthModel, dirs);
        if (!m) {
            return tl::unexpected(m.error());
        }
        out.main = std::make_unique<ModelField>(std::move(*m));
    }
    if (spec.crustal) {
        auto hr = field::loadModel("wmmhr2025", dirs);
        if (!hr) {
            return tl::unexpected(hr.error());
        }
        auto base = field::loadModel("wmm2025", dirs);
        if (!base) {
            return tl::unexpected(base.error());
        }
        out.crustal = std::make_unique<DifferenceField>(std::move(*hr), std::move(*base));
    }
    return out;
}

}  // namespace magcal::sim
