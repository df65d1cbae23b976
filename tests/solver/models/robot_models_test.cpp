// The robot models the project ships (configs/robots/), parsed with urdfdom and checked against the
// published figures they were written from; cross-checked against the upstream URDFs in
// ../shared/models when that folder exists. The expected numbers below are typed in from the sources
// (Franka FCI documentation, Gaz et al. 2019, Unitree), not read back from the files under test.
#include <gtest/gtest.h>

#include <mujoco/mujoco.h>
#include <unistd.h>
#include <urdf_parser/urdf_parser.h>
#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <numbers>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "test_paths.hpp"

namespace {

using ciid::test::config_path;
using ciid::test::have_shared_models;
using ciid::test::shared_model;
using Model = urdf::ModelInterfaceSharedPtr;
using JointValues = std::map<std::string, double>;

constexpr double kPi = std::numbers::pi;

Model load(const std::filesystem::path& path) {
  Model m = urdf::parseURDFFile(path.string());
  if (!m) ADD_FAILURE() << "urdfdom could not parse " << path;
  return m;
}

Model panda() { return load(config_path("robots/panda/panda.urdf")); }
Model go2() { return load(config_path("robots/go2/go2.urdf")); }

Eigen::Isometry3d to_eigen(const urdf::Pose& p) {
  double x = 0, y = 0, z = 0, w = 1;
  p.rotation.getQuaternion(x, y, z, w);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
  t.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return t;
}

Eigen::Vector3d to_eigen(const urdf::Vector3& v) { return {v.x, v.y, v.z}; }

// Root-to-link placement by walking parent joints: origin, then the joint motion about/along its axis.
Eigen::Isometry3d fk(const Model& m, const std::string& link, const JointValues& q = {}) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  urdf::LinkConstSharedPtr l = m->getLink(link);
  EXPECT_TRUE(l) << "no link " << link;
  while (l && l->parent_joint) {
    const urdf::JointSharedPtr& j = l->parent_joint;
    Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
    const auto it = q.find(j->name);
    const double qj = it == q.end() ? 0.0 : it->second;
    const Eigen::Vector3d axis = to_eigen(j->axis).normalized();
    if (j->type == urdf::Joint::REVOLUTE || j->type == urdf::Joint::CONTINUOUS) {
      motion.linear() = Eigen::AngleAxisd(qj, axis).toRotationMatrix();
    } else if (j->type == urdf::Joint::PRISMATIC) {
      motion.translation() = qj * axis;
    }
    t = to_eigen(j->parent_to_joint_origin_transform) * motion * t;
    l = m->getLink(j->parent_link_name);
  }
  return t;
}

double total_mass(const Model& m) {
  double sum = 0;
  for (const auto& [name, link] : m->links_)
    if (link->inertial) sum += link->inertial->mass;
  return sum;
}

double link_mass(const Model& m, const std::string& name) {
  const auto l = m->getLink(name);
  return l && l->inertial ? l->inertial->mass : 0.0;
}

Eigen::Matrix3d inertia(const urdf::Inertial& in) {
  Eigen::Matrix3d i;
  i << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
  return i;
}

// Whole-robot centre of mass at q (world coordinates of the root).
Eigen::Vector3d com(const Model& m, const JointValues& q = {}) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& [name, link] : m->links_)
    if (link->inertial)
      c += link->inertial->mass * (fk(m, name, q) * to_eigen(link->inertial->origin).translation());
  return c / total_mass(m);
}

std::vector<urdf::JointSharedPtr> moving_joints(const Model& m) {
  std::vector<urdf::JointSharedPtr> out;
  for (const auto& [name, j] : m->joints_)
    if (j->type != urdf::Joint::FIXED) out.push_back(j);
  return out;
}

std::set<std::string> names_of(const std::vector<urdf::JointSharedPtr>& js) {
  std::set<std::string> s;
  for (const auto& j : js) s.insert(j->name);
  return s;
}

// Every inertia positive definite and physically realizable: principal moments satisfy
// l_i <= l_j + l_k. The relative slack covers the 4-5 significant digits the sources publish.
void expect_physical_inertias(const Model& m) {
  int checked = 0;
  for (const auto& [name, link] : m->links_) {
    if (!link->inertial) continue;
    ++checked;
    EXPECT_GT(link->inertial->mass, 0.0) << name;
    const Eigen::Vector3d l =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(inertia(*link->inertial)).eigenvalues();
    EXPECT_GT(l.minCoeff(), 0.0) << name << " inertia not positive definite";
    const double slack = 1e-9 * l.maxCoeff();
    EXPECT_LE(l(0), l(1) + l(2) + slack) << name;
    EXPECT_LE(l(1), l(0) + l(2) + slack) << name;
    EXPECT_LE(l(2), l(0) + l(1) + slack) << name << " breaks the triangle inequality";
  }
  EXPECT_GT(checked, 0);
}

void expect_no_meshes(const Model& m) {
  for (const auto& [name, link] : m->links_)
    for (const auto& c : link->collision_array) {
      ASSERT_TRUE(c->geometry) << name;
      EXPECT_NE(c->geometry->type, urdf::Geometry::MESH) << name << " has a mesh collision";
    }
}

std::vector<std::pair<Eigen::Vector3d, double>> spheres_of(const Model& m, const std::string& link) {
  std::vector<std::pair<Eigen::Vector3d, double>> out;
  const auto l = m->getLink(link);
  if (!l) return out;
  for (const auto& c : l->collision_array)
    if (c->geometry->type == urdf::Geometry::SPHERE)
      out.emplace_back(to_eigen(c->origin).translation(),
                       std::static_pointer_cast<urdf::Sphere>(c->geometry)->radius);
  return out;
}

// ---------------------------------------------------------------------------------------------------
// Panda: published figures.

// Franka FCI "Denavit-Hartenberg parameters" (Craig convention): a, d, alpha per row; last row flange.
struct DhRow {
  double a, d, alpha;
};
constexpr std::array<DhRow, 8> kPandaDh{{{0, 0.333, 0},
                                         {0, 0, -kPi / 2},
                                         {0, 0.316, kPi / 2},
                                         {0.0825, 0, kPi / 2},
                                         {-0.0825, 0.384, -kPi / 2},
                                         {0, 0, kPi / 2},
                                         {0.088, 0, kPi / 2},
                                         {0, 0.107, 0}}};

// T_{i-1,i} = RotX(alpha) TransX(a) RotZ(theta) TransZ(d), written out independently of the URDF path.
Eigen::Isometry3d dh_flange(const std::array<double, 7>& q) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (std::size_t i = 0; i < kPandaDh.size(); ++i) {
    const auto& r = kPandaDh[i];
    const double th = i < 7 ? q[i] : 0.0;
    const double ca = std::cos(r.alpha), sa = std::sin(r.alpha), ct = std::cos(th), st = std::sin(th);
    Eigen::Matrix4d a;
    a << ct, -st, 0, r.a,                  //
        st * ca, ct * ca, -sa, -sa * r.d,  //
        st * sa, ct * sa, ca, ca * r.d,    //
        0, 0, 0, 1;
    t = t * Eigen::Isometry3d(a);
  }
  return t;
}

// Franka FCI "Limits for Panda".
constexpr std::array<double, 7> kPandaQMin{-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973};
constexpr std::array<double, 7> kPandaQMax{2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973};
constexpr std::array<double, 7> kPandaDqMax{2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100};
constexpr std::array<double, 7> kPandaTauMax{87, 87, 87, 87, 12, 12, 12};
// Gaz et al. 2019, supplementary Table IX, link masses 1..7 (kg).
constexpr std::array<double, 7> kGazMass{4.970684, 0.646926, 3.228604, 3.587895,
                                         1.225946, 1.666555, 0.735522};

std::string panda_joint(int i) { return "panda_joint" + std::to_string(i + 1); }

JointValues panda_q(const std::array<double, 7>& q) {
  JointValues v;
  for (int i = 0; i < 7; ++i) v[panda_joint(i)] = q[i];
  return v;
}

std::array<double, 7> random_panda_q(std::mt19937& rng) {
  std::array<double, 7> q{};
  for (int i = 0; i < 7; ++i)
    q[i] = std::uniform_real_distribution<double>(kPandaQMin[i], kPandaQMax[i])(rng);
  return q;
}

TEST(PandaModel, JointsAndLinksAreNamedAsTheFrankaDescription) {
  const Model m = panda();
  ASSERT_TRUE(m);
  EXPECT_EQ(m->getRoot()->name, "panda_link0");
  const auto js = moving_joints(m);
  ASSERT_EQ(js.size(), 7u);
  std::set<std::string> expected;
  for (int i = 0; i < 7; ++i) expected.insert(panda_joint(i));
  EXPECT_EQ(names_of(js), expected);
  for (const auto& j : js) EXPECT_EQ(j->type, urdf::Joint::REVOLUTE) << j->name;
  for (int i = 0; i <= 8; ++i) EXPECT_TRUE(m->getLink("panda_link" + std::to_string(i))) << i;
  // The chain is serial: joint i connects link i-1 to link i.
  for (int i = 0; i < 7; ++i) {
    const auto j = m->getJoint(panda_joint(i));
    EXPECT_EQ(j->parent_link_name, "panda_link" + std::to_string(i));
    EXPECT_EQ(j->child_link_name, "panda_link" + std::to_string(i + 1));
  }
}

TEST(PandaModel, LimitsAreFrankasPublishedOnes) {
  const Model m = panda();
  ASSERT_TRUE(m);
  for (int i = 0; i < 7; ++i) {
    const auto j = m->getJoint(panda_joint(i));
    ASSERT_TRUE(j && j->limits) << panda_joint(i);
    EXPECT_DOUBLE_EQ(j->limits->lower, kPandaQMin[i]) << panda_joint(i);
    EXPECT_DOUBLE_EQ(j->limits->upper, kPandaQMax[i]) << panda_joint(i);
    EXPECT_DOUBLE_EQ(j->limits->velocity, kPandaDqMax[i]) << panda_joint(i);
    EXPECT_DOUBLE_EQ(j->limits->effort, kPandaTauMax[i]) << panda_joint(i);
  }
}

TEST(PandaModel, MassesAreGazEtAlPlusBaseAndTool) {
  const Model m = panda();
  ASSERT_TRUE(m);
  double links_1_7 = 0;
  for (int i = 0; i < 7; ++i) {
    EXPECT_DOUBLE_EQ(link_mass(m, "panda_link" + std::to_string(i + 1)), kGazMass[i]) << i + 1;
    links_1_7 += link_mass(m, "panda_link" + std::to_string(i + 1));
  }
  EXPECT_NEAR(links_1_7, 16.062132, 1e-9);
  // Arm without tool: the datasheet's "approx. 18 kg" (link 0 is sized to close the gap).
  EXPECT_NEAR(links_1_7 + link_mass(m, "panda_link0"), 18.0, 1e-6);
  // The tool is 1 kg, within the 3 kg payload; the pad and flange frames carry no mass.
  EXPECT_DOUBLE_EQ(link_mass(m, "sanding_tool"), 1.0);
  EXPECT_FALSE(m->getLink("sanding_pad")->inertial);
  EXPECT_NEAR(total_mass(m), 19.0, 1e-6);
}

TEST(PandaModel, InertiasArePhysicalAndCollisionHasNoMeshes) {
  const Model m = panda();
  ASSERT_TRUE(m);
  expect_physical_inertias(m);
  expect_no_meshes(m);
  // Every moving link has collision geometry, so self- and environment contact can see it.
  for (int i = 0; i <= 7; ++i)
    EXPECT_FALSE(m->getLink("panda_link" + std::to_string(i))->collision_array.empty()) << i;
}

TEST(PandaModel, FlangeMatchesTheDhTable) {
  const Model m = panda();
  ASSERT_TRUE(m);
  // q = 0: the published home geometry, flange at (a7, 0, d1 + d3 + d5 - d_flange), pointing down.
  const Eigen::Isometry3d t0 = fk(m, "panda_link8");
  EXPECT_TRUE(t0.translation().isApprox(Eigen::Vector3d(0.088, 0, 0.926), 1e-12))
      << t0.translation().transpose();
  EXPECT_TRUE(t0.translation().isApprox(dh_flange({}).translation(), 1e-12));
  EXPECT_TRUE(t0.linear().isApprox(dh_flange({}).linear(), 1e-12));
  EXPECT_TRUE((t0.linear().col(2)).isApprox(Eigen::Vector3d(0, 0, -1), 1e-12));
  // Random configurations: full pose agrees, so every joint origin and axis follows the DH table.
  std::mt19937 rng(7);
  for (int k = 0; k < 50; ++k) {
    const auto q = random_panda_q(rng);
    const Eigen::Isometry3d a = fk(m, "panda_link8", panda_q(q));
    const Eigen::Isometry3d b = dh_flange(q);
    EXPECT_LT((a.translation() - b.translation()).norm(), 1e-12);
    EXPECT_LT((a.linear() - b.linear()).norm(), 1e-12);
  }
}

TEST(PandaModel, SandingPadGivesACentreSphereOnTheFaceAndFourRimSpheresBehindIt) {
  const Model m = panda();
  ASSERT_TRUE(m);
  const auto pad = m->getLink("sanding_pad");
  ASSERT_TRUE(pad);
  // Pad face 0.110 m beyond the flange along its axis.
  const Eigen::Isometry3d flange_pad = fk(m, "panda_link8").inverse() * fk(m, "sanding_pad");
  EXPECT_TRUE(flange_pad.translation().isApprox(Eigen::Vector3d(0, 0, 0.110), 1e-12));
  EXPECT_TRUE(flange_pad.linear().isIdentity(1e-12));
  EXPECT_TRUE(fk(m, "sanding_pad").translation().isApprox(Eigen::Vector3d(0.088, 0, 0.816), 1e-12));

  const auto s = spheres_of(m, "sanding_pad");
  ASSERT_EQ(s.size(), 5u);
  ASSERT_EQ(pad->collision_array.size(), 5u);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  int on_circle = 0;
  int at_centre = 0;
  for (const auto& [c, r] : s) {
    EXPECT_DOUBLE_EQ(r, 0.008);
    centroid += c / 5.0;
    if (c.head<2>().norm() < 1e-12) {
      ++at_centre;
      EXPECT_NEAR(c.z(), -r, 1e-15) << "the centre sphere must be tangent to the face plane z = 0";
    } else if (std::abs(c.head<2>().norm() - 0.035) < 1e-12) {
      ++on_circle;
      // The domed face: a rim sphere touches a flat surface only past a tilt of 0.2 / 35 rad.
      EXPECT_NEAR(c.z(), -r - 2.0e-4, 1e-15) << "each rim sphere must stand 0.2 mm behind the face";
    }
  }
  EXPECT_EQ(at_centre, 1);
  EXPECT_EQ(on_circle, 4);
  EXPECT_LT(centroid.head<2>().norm(), 1e-12) << "pad contacts must be centred on the tool axis";
  // Nothing else on the tool reaches the face plane: the housing ends above the sphere tops.
  for (const auto& c : m->getLink("sanding_tool")->collision_array) {
    ASSERT_EQ(c->geometry->type, urdf::Geometry::CYLINDER);
    const auto cyl = std::static_pointer_cast<urdf::Cylinder>(c->geometry);
    const double bottom = to_eigen(c->origin).translation().z() + cyl->length / 2;  // in the tool frame
    EXPECT_LE(bottom, 0.110 - 2 * 0.008 + 1e-12);
  }
}

// ---------------------------------------------------------------------------------------------------
// Go2: published figures.

const std::array<std::string, 4> kLegs{"FL", "FR", "RL", "RR"};

// A left-right symmetric standing posture (hips splayed outwards, knees bent).
JointValues go2_stand() {
  JointValues q;
  for (const auto& leg : kLegs) {
    q[leg + "_hip_joint"] = leg[1] == 'L' ? 0.1 : -0.1;  // splayed outwards on both sides
    q[leg + "_thigh_joint"] = 0.8;
    q[leg + "_calf_joint"] = -1.5;
  }
  return q;
}

TEST(Go2Model, TwelveJointsNamedAsUnitreeAndFeetOnFixedJoints) {
  const Model m = go2();
  ASSERT_TRUE(m);
  EXPECT_EQ(m->getRoot()->name, "base");
  EXPECT_FALSE(m->getLink("world")) << "the loader adds the floating base";
  const auto js = moving_joints(m);
  ASSERT_EQ(js.size(), 12u);
  std::set<std::string> expected;
  for (const auto& leg : kLegs)
    for (const char* part : {"_hip_joint", "_thigh_joint", "_calf_joint"}) expected.insert(leg + part);
  EXPECT_EQ(names_of(js), expected);
  for (const auto& j : js) EXPECT_EQ(j->type, urdf::Joint::REVOLUTE) << j->name;
  for (const auto& leg : kLegs) {
    EXPECT_EQ(to_eigen(m->getJoint(leg + "_hip_joint")->axis), Eigen::Vector3d::UnitX());
    EXPECT_EQ(to_eigen(m->getJoint(leg + "_thigh_joint")->axis), Eigen::Vector3d::UnitY());
    EXPECT_EQ(to_eigen(m->getJoint(leg + "_calf_joint")->axis), Eigen::Vector3d::UnitY());
    const auto foot = m->getLink(leg + "_foot");
    ASSERT_TRUE(foot) << leg;
    ASSERT_TRUE(foot->parent_joint);
    EXPECT_EQ(foot->parent_joint->type, urdf::Joint::FIXED);
    EXPECT_EQ(foot->parent_joint->parent_link_name, leg + "_calf");
  }
}

TEST(Go2Model, FeetAreSpheresOfRadius22mmAtTheirFrames) {
  const Model m = go2();
  ASSERT_TRUE(m);
  for (const auto& leg : kLegs) {
    const auto s = spheres_of(m, leg + "_foot");
    ASSERT_EQ(s.size(), 1u) << leg;
    EXPECT_EQ(m->getLink(leg + "_foot")->collision_array.size(), 1u);
    EXPECT_DOUBLE_EQ(s[0].second, 0.022) << leg;
    EXPECT_TRUE(s[0].first.isZero(0)) << "the foot frame is the sphere centre";
  }
  // Legs straight down at q = 0: feet below the hips by thigh + calf = 2 x 0.213 m.
  for (const auto& leg : kLegs) {
    const double sx = leg[0] == 'F' ? 1 : -1, sy = leg[1] == 'L' ? 1 : -1;
    const Eigen::Vector3d p = fk(m, leg + "_foot").translation();
    EXPECT_TRUE(p.isApprox(Eigen::Vector3d(0.1934 * sx, (0.0465 + 0.0955) * sy, -0.426), 1e-12)) << leg;
  }
}

TEST(Go2Model, MassIsThePublishedFifteenKilograms) {
  const Model m = go2();
  ASSERT_TRUE(m);
  // Unitree: approx. 15 kg with battery. Trunk 6.921 + 4 x (hip 0.678 + thigh 1.152 + calf 0.154 + foot
  // 0.04).
  EXPECT_NEAR(total_mass(m), 6.921 + 4 * (0.678 + 1.152 + 0.154 + 0.04), 1e-9);
  EXPECT_NEAR(total_mass(m), 15.0, 0.5);
}

TEST(Go2Model, LimitsAreUnitreesPublishedOnes) {
  const Model m = go2();
  ASSERT_TRUE(m);
  for (const auto& leg : kLegs) {
    const bool front = leg[0] == 'F';
    const auto hip = m->getJoint(leg + "_hip_joint")->limits;
    const auto thigh = m->getJoint(leg + "_thigh_joint")->limits;
    const auto calf = m->getJoint(leg + "_calf_joint")->limits;
    ASSERT_TRUE(hip && thigh && calf) << leg;
    EXPECT_DOUBLE_EQ(hip->lower, -1.0472);
    EXPECT_DOUBLE_EQ(hip->upper, 1.0472);
    EXPECT_DOUBLE_EQ(thigh->lower, front ? -1.5708 : -0.5236) << leg;
    EXPECT_DOUBLE_EQ(thigh->upper, front ? 3.4907 : 4.5379) << leg;
    EXPECT_DOUBLE_EQ(calf->lower, -2.7227);
    EXPECT_DOUBLE_EQ(calf->upper, -0.83776);
    EXPECT_DOUBLE_EQ(hip->effort, 23.7);
    EXPECT_DOUBLE_EQ(thigh->effort, 23.7);
    EXPECT_DOUBLE_EQ(calf->effort, 45.43);
    EXPECT_DOUBLE_EQ(hip->velocity, 30.1);
    EXPECT_DOUBLE_EQ(thigh->velocity, 30.1);
    EXPECT_DOUBLE_EQ(calf->velocity, 15.70);
  }
}

TEST(Go2Model, InertiasArePhysicalAndLegsAreMirrorImages) {
  const Model m = go2();
  ASSERT_TRUE(m);
  expect_physical_inertias(m);
  expect_no_meshes(m);
  // Right legs mirror left legs in y (the same part flipped): I_R = S I_L S, c_R = S c_L, S = diag(1,-1,1).
  // Rear hips mirror front hips in x; thighs and calves are the same part front and rear.
  const Eigen::Matrix3d sy = Eigen::Vector3d(1, -1, 1).asDiagonal();
  const Eigen::Matrix3d sx = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  for (const char* part : {"_hip", "_thigh", "_calf", "_foot"}) {
    for (const char* fr : {"F", "R"}) {
      const auto l = m->getLink(std::string(fr) + "L" + part)->inertial;
      const auto r = m->getLink(std::string(fr) + "R" + part)->inertial;
      EXPECT_DOUBLE_EQ(l->mass, r->mass);
      EXPECT_TRUE((sy * inertia(*l) * sy).isApprox(inertia(*r), 1e-12)) << fr << part;
      EXPECT_TRUE((sy * to_eigen(l->origin).translation()).isApprox(to_eigen(r->origin).translation(), 1e-12))
          << fr << part;
    }
  }
  const auto fl = m->getLink("FL_hip")->inertial;
  const auto rl = m->getLink("RL_hip")->inertial;
  EXPECT_TRUE((sx * inertia(*fl) * sx).isApprox(inertia(*rl), 1e-12));
  EXPECT_TRUE((sx * to_eigen(fl->origin).translation()).isApprox(to_eigen(rl->origin).translation(), 1e-12));
  // Hence the whole-robot centre of mass lies in the sagittal plane, in any left-right symmetric stance.
  EXPECT_NEAR(com(m).y(), 0.0, 1e-12);
  EXPECT_NEAR(com(m, go2_stand()).y(), 0.0, 1e-12);
}

// ---------------------------------------------------------------------------------------------------
// Cross-checks against the upstream files (different sources: tolerances stated per check).

void expect_same_joint(const Model& ours, const Model& up, const std::string& name, double origin_tol) {
  const auto a = ours->getJoint(name);
  const auto b = up->getJoint(name);
  ASSERT_TRUE(a && b) << name;
  EXPECT_EQ(a->type, b->type) << name;
  EXPECT_TRUE(to_eigen(a->axis).normalized().isApprox(to_eigen(b->axis).normalized(), 1e-12)) << name;
  const Eigen::Isometry3d ta = to_eigen(a->parent_to_joint_origin_transform);
  const Eigen::Isometry3d tb = to_eigen(b->parent_to_joint_origin_transform);
  EXPECT_LT((ta.translation() - tb.translation()).norm(), origin_tol) << name;
  EXPECT_LT((ta.linear() - tb.linear()).norm(), 1e-9) << name;
  ASSERT_TRUE(a->limits && b->limits) << name;
  // Both quote the manufacturer's figures; upstream rounds some to fewer digits (2.175 vs 2.1750).
  EXPECT_NEAR(a->limits->lower, b->limits->lower, 1e-4) << name;
  EXPECT_NEAR(a->limits->upper, b->limits->upper, 1e-4) << name;
  EXPECT_NEAR(a->limits->velocity, b->limits->velocity, 1e-4) << name;
  EXPECT_NEAR(a->limits->effort, b->limits->effort, 1e-4) << name;
}

TEST(PandaModel, AgreesWithUpstreamFrankaDescription) {
  if (!have_shared_models()) GTEST_SKIP() << "no ../shared/models";
  const Model ours = panda();
  const Model up = load(shared_model("panda/panda_collision.urdf"));
  ASSERT_TRUE(ours && up);
  for (int i = 0; i < 7; ++i) expect_same_joint(ours, up, panda_joint(i), 1e-12);
  // Same source (Gaz et al.) for links 1..7: masses identical; centres of mass too, except link 1's z,
  // which a fixed base cannot identify (Gaz: -0.1750; franka_description: -0.04762).
  for (int i = 1; i <= 7; ++i) {
    const std::string n = "panda_link" + std::to_string(i);
    EXPECT_DOUBLE_EQ(link_mass(ours, n), link_mass(up, n)) << n;
    const Eigen::Vector3d ca = to_eigen(ours->getLink(n)->inertial->origin).translation();
    const Eigen::Vector3d cb = to_eigen(up->getLink(n)->inertial->origin).translation();
    EXPECT_LT((ca - cb).head(i == 1 ? 2 : 3).norm(), 1e-12) << n;
    EXPECT_TRUE(inertia(*ours->getLink(n)->inertial).isApprox(inertia(*up->getLink(n)->inertial), 1e-12))
        << n;
  }
  // Arm totals differ only by link 0 (ours 1.94 kg to reach the datasheet's 18 kg, upstream 0.63 kg): 10%.
  double arm_up = 0;
  for (int i = 0; i <= 7; ++i) arm_up += link_mass(up, "panda_link" + std::to_string(i));
  EXPECT_NEAR(18.0, arm_up, 0.10 * arm_up);
  // Independent kinematics: the flange pose agrees at random configurations.
  std::mt19937 rng(11);
  for (int k = 0; k < 20; ++k) {
    const JointValues q = panda_q(random_panda_q(rng));
    EXPECT_TRUE(fk(ours, "panda_link8", q).isApprox(fk(up, "panda_link8", q), 1e-12));
  }
}

TEST(Go2Model, AgreesWithUpstreamUnitreeDescription) {
  if (!have_shared_models()) GTEST_SKIP() << "no ../shared/models";
  const Model ours = go2();
  const Model up = load(shared_model("go2/go2_description.urdf"));
  ASSERT_TRUE(ours && up);
  EXPECT_EQ(names_of(moving_joints(ours)), names_of(moving_joints(up)));
  for (const auto& j : moving_joints(ours)) expect_same_joint(ours, up, j->name, 1e-12);
  // Upstream adds 12 rotor links (1.068 kg) and head masses that we leave out: 16.1 vs 15.0 kg, within 10%.
  EXPECT_NEAR(total_mass(ours), total_mass(up), 0.10 * total_mass(up));
  for (const auto& leg : kLegs)
    for (const char* part : {"_hip", "_thigh", "_calf"}) {
      const std::string n = leg + part;
      EXPECT_DOUBLE_EQ(link_mass(ours, n), link_mass(up, n)) << n;
      EXPECT_TRUE(inertia(*ours->getLink(n)->inertial).isApprox(inertia(*up->getLink(n)->inertial), 1e-12))
          << n;
    }
  // Foot contact centres: upstream offsets its sphere by 2 mm inside the foot frame; ours sits at it.
  const JointValues q = go2_stand();
  for (const auto& leg : kLegs) {
    const auto s_up = spheres_of(up, leg + "_foot");
    ASSERT_EQ(s_up.size(), 1u) << leg;
    EXPECT_DOUBLE_EQ(s_up[0].second, 0.022);
    const Eigen::Vector3d p_up = fk(up, leg + "_foot", q) * s_up[0].first;
    const Eigen::Vector3d p_ours = fk(ours, leg + "_foot", q).translation();
    EXPECT_LT((p_up - p_ours).norm(), 0.003) << leg;
  }
}

// ---------------------------------------------------------------------------------------------------
// Independent parser and kinematics: MuJoCo loads the same files (links kept apart, inertias only
// from <inertial>, as the dynamics cross-checks need) and must see the same mass and frame poses.

struct MjModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct MjDataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using MjModelPtr = std::unique_ptr<mjModel, MjModelDeleter>;
using MjDataPtr = std::unique_ptr<mjData, MjDataDeleter>;

MjModelPtr load_mujoco(const std::filesystem::path& urdf, const std::string& tag) {
  std::ifstream in(urdf);
  std::stringstream text;
  text << in.rdbuf();
  std::string xml = text.str();
  const std::size_t robot = xml.find("<robot");
  const std::size_t open_end = robot == std::string::npos ? robot : xml.find('>', robot);
  if (open_end == std::string::npos) {
    ADD_FAILURE() << "no <robot> element in " << urdf;
    return nullptr;
  }
  xml.insert(open_end + 1, R"(<mujoco><compiler fusestatic="false" inertiafromgeom="false"/></mujoco>)");
  // MuJoCo loads from a file; the pid keeps concurrent runs (several worktrees share /tmp) apart.
  const auto tmp = std::filesystem::temp_directory_path() /
                   ("ciid_test_robot_models_" + tag + "_" + std::to_string(getpid()) + ".urdf");
  std::ofstream(tmp) << xml;
  std::array<char, 1000> err{};
  MjModelPtr m(mj_loadXML(tmp.c_str(), nullptr, err.data(), static_cast<int>(err.size())));
  std::filesystem::remove(tmp);
  if (!m) ADD_FAILURE() << "MuJoCo could not load " << urdf << ": " << err.data();
  return m;
}

Eigen::Isometry3d mj_body_pose(const mjModel* m, const mjData* d, const std::string& body) {
  const int id = mj_name2id(m, mjOBJ_BODY, body.c_str());
  EXPECT_GE(id, 0) << "MuJoCo has no body " << body;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (id < 0) return t;
  t.linear() = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(d->xmat + 9 * id);
  t.translation() = Eigen::Map<const Eigen::Vector3d>(d->xpos + 3 * id);
  return t;
}

void expect_mujoco_agrees(const Model& ours, const std::filesystem::path& file, const std::string& tag,
                          const std::vector<std::string>& frames) {
  const MjModelPtr m = load_mujoco(file, tag);
  ASSERT_TRUE(m);
  const auto joints = moving_joints(ours);
  ASSERT_EQ(m->nv, static_cast<int>(joints.size()));
  double mass = 0;
  for (int b = 0; b < m->nbody; ++b) mass += m->body_mass[b];
  EXPECT_NEAR(mass, total_mass(ours), 1e-12);
  int geoms = 0;
  for (const auto& [name, link] : ours->links_) geoms += static_cast<int>(link->collision_array.size());
  EXPECT_EQ(m->ngeom, geoms);

  const MjDataPtr d(mj_makeData(m.get()));
  std::mt19937 rng(3);
  for (int k = 0; k < 20; ++k) {
    JointValues q;
    for (const auto& j : joints) {
      const double qj = std::uniform_real_distribution<double>(j->limits->lower, j->limits->upper)(rng);
      q[j->name] = qj;
      const int id = mj_name2id(m.get(), mjOBJ_JOINT, j->name.c_str());
      ASSERT_GE(id, 0) << j->name;
      d->qpos[m->jnt_qposadr[id]] = qj;
    }
    mj_kinematics(m.get(), d.get());
    for (const auto& f : frames) {
      const Eigen::Isometry3d a = fk(ours, f, q);
      const Eigen::Isometry3d b = mj_body_pose(m.get(), d.get(), f);
      EXPECT_LT((a.translation() - b.translation()).norm(), 1e-12) << f;
      EXPECT_LT((a.linear() - b.linear()).norm(), 1e-12) << f;
    }
  }
}

TEST(PandaModel, MujocoSeesTheSameMassAndFrames) {
  expect_mujoco_agrees(panda(), config_path("robots/panda/panda.urdf"), "panda",
                       {"panda_link4", "panda_link8", "sanding_pad"});
}

TEST(Go2Model, MujocoSeesTheSameMassAndFrames) {
  expect_mujoco_agrees(go2(), config_path("robots/go2/go2.urdf"), "go2",
                       {"FL_foot", "FR_foot", "RL_foot", "RR_foot", "RR_thigh"});
}

}  // namespace
