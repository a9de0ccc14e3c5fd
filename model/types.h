// Plain value types shared by every stage. No behaviour, no dependencies but Eigen.
#pragma once
#include <Eigen/Core>
#include <cstdint>

namespace gyrod {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// One IMU reading in the body frame, as the model consumes it.
struct ImuSample {
    int64_t t_ns = 0;                // CLOCK_MONOTONIC (or a source clock mapped to it), ns
    Vec3 gyro_rad_s = Vec3::Zero();  // angular rate, body frame after the mount matrix, rad/s
    Vec3 accel_m_s2 = Vec3::Zero();  // specific force, body frame, m/s^2 (valid if has_accel)
    int64_t accel_t_ns = 0;          // when that accel reading was taken; 0 = with the gyro (the same scan)
    double temp_c = 0.0;             // sensor temperature, degC (valid if has_temp)
    bool has_accel = false;
    bool has_temp = false;
};

constexpr double kStandardGravity_m_s2 = 9.80665;
constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;

inline bool all_finite(const Vec3& v) { return v.allFinite(); }

}  // namespace gyrod
