// Cross-check against MuJoCo 2.2.2 (independent implementation, test-only): M, b and every link's
// Jacobian agree at random states, fixed and floating base. The issue asks for 1e-9 relative; the
// test holds 1e-12 because agreement measured here is about 1e-15.
//
// What MuJoCo is given: the same URDF, rewritten by mujoco_urdf.hpp so its quirks do not blur the
// comparison (pre-diagonalized inertias, fusestatic off so every link stays a body, a floating
// joint from a `world` link for a floating base).
// Convention map: MuJoCo's free joint has qpos (pos, quat w x y z) and qvel (world linear velocity,
// body angular velocity); ours is (pos, quat x y z w) and (body linear, body angular).
#include <mujoco/mujoco.h>

#include <filesystem>

#include "model_cases.hpp"
#include "mujoco_urdf.hpp"

namespace ciid::test {
namespace {

using namespace ciid::dynamics;

struct MujocoModel {
  mjModel* m = nullptr;
  mjData* d = nullptr;
  ~MujocoModel() {
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }
};

class MujocoCrossCheck : public testing::TestWithParam<ModelCase> {};

TEST_P(MujocoCrossCheck, MassMatrixBiasFrameJacobiansAndAngularMomentumAgree) {
  const ModelCase& c = GetParam();
  if (c.label == "UpstreamAnymalC")
    GTEST_SKIP() << "MuJoCo refuses ANYmal C's camera inertias (triangle inequality); covered by identities";
  CIID_LOAD_CASE_OR_SKIP(c, model);
  const std::filesystem::path tmp = std::filesystem::path(testing::TempDir()) /
                                    ("ciid_mj_" + c.label + "_" + std::to_string(::getpid()) + ".urdf");
  MujocoUrdfOptions mo;
  mo.floating = c.floating;
  write_mujoco_urdf(c.file, model.frames[0].name, mo, tmp);
  MujocoModel mj;
  char err[1000] = "";
  mj.m = mj_loadXML(tmp.string().c_str(), nullptr, err, sizeof(err));
  std::filesystem::remove(tmp);
  ASSERT_NE(mj.m, nullptr) << err;
  mj.d = mj_makeData(mj.m);
  const mjModel* m = mj.m;
  mjData* d = mj.d;
  ASSERT_EQ(m->nv, model.nv);
  ASSERT_EQ(m->nq, model.nq);

  // Index maps: our v index -> MuJoCo dof, our q index -> MuJoCo qpos, by joint name.
  std::vector<int> vmap(std::size_t(model.nv)), qmap(std::size_t(model.nq));
  int free_q = -1, free_v = -1;
  for (int j = 0; j < m->njnt; ++j) {
    if (m->jnt_type[j] == mjJNT_FREE) {
      free_q = m->jnt_qposadr[j];
      free_v = m->jnt_dofadr[j];
      continue;
    }
    const BodyIndex b = find_joint(model, mj_id2name(m, mjOBJ_JOINT, j));
    ASSERT_GE(b, 1) << mj_id2name(m, mjOBJ_JOINT, j);
    vmap[std::size_t(model.bodies[std::size_t(b)].joint.idx_v)] = m->jnt_dofadr[j];
    qmap[std::size_t(model.bodies[std::size_t(b)].joint.idx_q)] = m->jnt_qposadr[j];
  }
  ASSERT_EQ(free_v >= 0, model.floating_base);

  Data data(model);
  std::mt19937 rng(11);
  Eigen::MatrixXd Mmj(model.nv, model.nv);
  Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor> jp(3, model.nv), jr(3, model.nv);
  Matrix6Xd J(6, model.nv);
  for (int s = 0; s < 4; ++s) {
    const Eigen::VectorXd q = random_configuration(model, rng), v = random_vector(model.nv, rng, 2.0);
    // T maps our v to MuJoCo's qvel (qvel = T v); P is the index permutation inside it.
    Eigen::MatrixXd T = Eigen::MatrixXd::Zero(model.nv, model.nv), Tdot = T;
    const int j0 = model.joint_v_offset();
    for (int k = j0; k < model.nv; ++k) T(vmap[std::size_t(k)], k) = 1.0;
    for (int k = model.joint_q_offset(); k < model.nq; ++k) d->qpos[qmap[std::size_t(k)]] = q[k];
    if (model.floating_base) {
      const Eigen::Quaterniond quat(q[6], q[3], q[4], q[5]);
      const Eigen::Matrix3d R = quat.toRotationMatrix();
      for (int i = 0; i < 3; ++i) d->qpos[free_q + i] = q[i];
      d->qpos[free_q + 3] = q[6];
      d->qpos[free_q + 4] = q[3];
      d->qpos[free_q + 5] = q[4];
      d->qpos[free_q + 6] = q[5];
      T.block(free_v, 0, 3, 3) = R;
      T.block(free_v + 3, 3, 3, 3).setIdentity();
      // d/dt (R v_lin) = R a_lin + R [ω]× v_lin: the part of MuJoCo's acceleration our a does not hold.
      Tdot.block(free_v, 0, 3, 3) = R * skew(v.segment<3>(3));
    }
    const Eigen::VectorXd qvel = T * v;
    for (int k = 0; k < model.nv; ++k) d->qvel[k] = qvel[k];
    mj_forward(m, d);
    mj_fullM(m, Mmj.data(), d->qM);  // symmetric, so row/column-major does not matter
    const Eigen::Map<const Eigen::VectorXd> bias_mj(d->qfrc_bias, model.nv);

    const Eigen::MatrixXd M_expect = T.transpose() * Mmj * T;
    const Eigen::VectorXd b_expect = T.transpose() * (bias_mj + Mmj * (Tdot * v));
    const Eigen::MatrixXd M = crba(model, data, q);
    const Eigen::VectorXd b = nonlinear_effects(model, data, q, v);
    const double scaleM = M_expect.cwiseAbs().maxCoeff(),
                 scaleb = std::max(1.0, b_expect.cwiseAbs().maxCoeff());
    EXPECT_LT((M - M_expect).cwiseAbs().maxCoeff() / scaleM, 1e-12) << "state " << s;
    EXPECT_LT((b - b_expect).cwiseAbs().maxCoeff() / scaleb, 1e-12) << "state " << s;

    // Centroidal angular momentum: MuJoCo's subtree angular momentum of the robot's root body, about
    // that subtree's centre (which includes a fixed base's static root link: ours is moved there by
    // the linear momentum, L_c' = L_c + (c − c') × P).
    mj_subtreeVel(m, d);
    int root = -1;
    for (int body = 1; body < m->nbody; ++body)
      if (m->body_parentid[body] == 0) root = body;
    ASSERT_GT(root, 0);
    const Eigen::Vector3d L = centroidal_angular_momentum_matrix(model, data, q) * v;
    const Eigen::Vector3d P = data.mass * (com_jacobian(model, data, q) * v);
    const Eigen::Map<const Eigen::Vector3d> c_mj(d->subtree_com + 3 * root),
        L_mj(d->subtree_angmom + 3 * root);
    const Eigen::Vector3d L_at_mj = L + (data.com - c_mj).cross(P);
    EXPECT_LT((L_at_mj - L_mj).norm(), 1e-12 * std::max(1.0, L_mj.norm())) << "state " << s;

    compute_joint_jacobians(model, data, q);
    int checked = 0;
    for (FrameIndex f = 0; f < model.nframes(); ++f) {
      const std::string& name = model.frames[std::size_t(f)].name;
      const int body = mj_name2id(m, mjOBJ_BODY, name.c_str());
      if (body < 0) {
        // Only the root of a fixed-base robot may be MuJoCo's world itself.
        EXPECT_EQ(f, 0) << name;
        continue;
      }
      mj_jacBody(m, d, jp.data(), jr.data(), body);
      Eigen::MatrixXd Jmj(6, model.nv);
      Jmj.topRows(3) = jp;
      Jmj.bottomRows(3) = jr;
      const Eigen::MatrixXd J_expect = Jmj * T;
      frame_jacobian(model, data, f, J);
      const double scale = std::max(1.0, J_expect.cwiseAbs().maxCoeff());
      EXPECT_LT((J - J_expect).cwiseAbs().maxCoeff() / scale, 1e-12) << name << " state " << s;
      // Frame placements agree too (MuJoCo's xpos/xmat of the link body).
      const SE3 oMf = frame_placement(model, data, f);
      const Eigen::Map<const Eigen::Vector3d> xpos(d->xpos + 3 * body);
      const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> xmat(d->xmat + 9 * body);
      EXPECT_LT((oMf.p - xpos).norm(), 1e-12) << name;
      EXPECT_LT((oMf.R - xmat).norm(), 1e-12) << name;
      ++checked;
    }
    EXPECT_GE(checked, model.nframes() - 1);
  }
}

INSTANTIATE_TEST_SUITE_P(Robots, MujocoCrossCheck, testing::ValuesIn(model_cases()), case_name);

}  // namespace
}  // namespace ciid::test
