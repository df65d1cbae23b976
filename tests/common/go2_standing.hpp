#pragma once
// The Go2 standing on z = 0: the base height at which its feet (spheres of radius 0.022 m) touch the
// ground with the joints at a posture and the base level. The controller, daemon and integration
// tests and the control benchmark all start the robot this way.
#include <Eigen/Dense>
#include <cstddef>

#include "ciid/dynamics/algorithms.hpp"
#include "ciid/dynamics/model.hpp"

namespace ciid::test {

constexpr double kGo2FootRadius = 0.022;

inline double go2_standing_height(const dynamics::Model& m, const Eigen::VectorXd& joints_q) {
  Eigen::VectorXd q = dynamics::neutral_configuration(m);
  q.tail(joints_q.size()) = joints_q;
  dynamics::Data d(m);
  dynamics::forward_kinematics(m, d, q);
  dynamics::update_frame_placements(m, d);
  return kGo2FootRadius - d.oMf[static_cast<std::size_t>(dynamics::find_frame(m, "FL_foot"))].p.z();
}

}  // namespace ciid::test
