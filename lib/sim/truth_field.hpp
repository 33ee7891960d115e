#pragma once
/// @file truth_field.hpp
/// @brief The truth main field and crustal field from lib/field models, as sim::MainField.
///
/// The truth model may evaluate outside its nominal validity (the simulator wants a smooth
/// "true" field, not a validity check): time and height extrapolation are allowed here. The
/// reference the calibrator uses (lib/field, in the replay) keeps its own checks.

#include <filesystem>
#include <memory>
#include <span>

#include "core/result.hpp"
#include "field/reference_field.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"

namespace magcal::sim {

/// One lib/field model as the truth main field.
class ModelField final : public MainField {
public:
    explicit ModelField(field::ReferenceField model) noexcept;
    bool fieldItrs(double t_unix_s, const geo::GeodeticPoint& point,
                   const Eigen::Vector3d& pos_itrs_m,
                   Eigen::Vector3d& field_itrs_nT) const noexcept override;

private:
    field::ReferenceField m_model;
};

/// The crustal field as the difference of a high-degree and a main-field model
/// (WMMHR2025 − WMM2025: about 3 nT RMS at 500 km).
class DifferenceField final : public MainField {
public:
    DifferenceField(field::ReferenceField high, field::ReferenceField base) noexcept;
    bool fieldItrs(double t_unix_s, const geo::GeodeticPoint& point,
                   const Eigen::Vector3d& pos_itrs_m,
                   Eigen::Vector3d& field_itrs_nT) const noexcept override;

private:
    field::ReferenceField m_high;
    field::ReferenceField m_base;
};

/// The fields a scenario asks for.
struct TruthFields {
    std::unique_ptr<MainField> main;
    std::unique_ptr<MainField> crustal;  ///< null unless `field.crustal`
};

/// Load `spec.truthModel` ("dipole" needs no file) and, with `spec.crustal`, wmmhr2025 and
/// wmm2025, from the model search path `dirs` (field::modelSearchPath).
/// @return the fields, or the load error naming the model and the directories searched
Result<TruthFields> loadTruthFields(const FieldSpec& spec,
                                    std::span<const std::filesystem::path> dirs);

}  // namespace magcal::sim
