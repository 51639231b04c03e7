// Pinocchio's C++, without Python, on what shared/urdf/benches/chain.rs times teleop's chain on
// (docs/benchmarks.md): the Panda of assets/robots/panda.urdf with its finger joints locked at
// neutral, tip panda_hand, gravity 9.81 along -z, at the benchmark's state (Q, QD and QDD read
// from the Rust file, so that all three timings run the same numbers). Prints the torques it
// gets (to be compared with the Rust side's) and ns per call: the best and the median of 15
// samples of 20 000 calls each.
//
// Built against the pip wheels in target/venv (.ci/python-requirements.txt: their cmeel prefix
// has Pinocchio's headers and libraries), plus two header-only wheels the runtime wheels leave
// out, Eigen's and urdfdom's headers:
//
//   target/venv/bin/pip download --no-deps -d /tmp/h cmeel-eigen cmeel-urdfdom-headers
//   for w in /tmp/h/*.whl; do python3 -m zipfile -e "$w" /tmp/h/x; done
//   P=target/venv/lib/python3.11/site-packages/cmeel.prefix H=/tmp/h/x/cmeel.prefix/include
//   g++ -O3 -DNDEBUG -std=c++17 -I$P/include -I$H/eigen3 -I$H/urdfdom_headers \
//       -DPINOCCHIO_WITH_URDFDOM -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
//       -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
//       docs/bench/pinocchio_timing.cpp -L$P/lib -lpinocchio_parsers -lpinocchio_default \
//       -Wl,-rpath,$P/lib -o target/pinocchio_timing && target/pinocchio_timing .
//
// So every algorithm is compiled here from Pinocchio's headers (about 2 minutes); add
// -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION to call the wheel's precompiled instances in
// libpinocchio_default.so instead. Not -march=native: the wheel's libraries are built for
// baseline x86-64, and objects built with AVX alignment crash when the URDF parser fills them
// (and the Rust side is built for baseline x86-64 too).

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/parsers/urdf.hpp>

namespace pin = pinocchio;

// Q, QD or QDD as the Rust benchmark writes it: `const Q: [f64; 7] = [...];`.
static Eigen::VectorXd constant(const std::string &rust, const std::string &name) {
  std::smatch found;
  std::regex pattern("const " + name + R"(: \[f64; 7\] = \[([^\]]*)\];)");
  if (!std::regex_search(rust, found, pattern)) {
    std::fprintf(stderr, "no const %s in the Rust benchmark\n", name.c_str());
    std::exit(1);
  }
  std::vector<double> values;
  std::stringstream list(found[1].str());
  for (std::string item; std::getline(list, item, ',');) values.push_back(std::stod(item));
  return Eigen::Map<Eigen::VectorXd>(values.data(), values.size());
}

int main(int argc, char **argv) {
  std::string root = argc > 1 ? argv[1] : ".";
  std::ifstream file(root + "/shared/urdf/benches/chain.rs");
  std::string rust((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  Eigen::VectorXd q = constant(rust, "Q"), v = constant(rust, "QD"), a = constant(rust, "QDD");

  pin::Model full;
  pin::urdf::buildModel(root + "/assets/robots/panda.urdf", full);
  std::vector<pin::JointIndex> lock = {full.getJointId("panda_finger_joint1"),
                                       full.getJointId("panda_finger_joint2")};
  pin::Model model = pin::buildReducedModel(full, lock, pin::neutral(full));
  model.gravity.linear(Eigen::Vector3d(0, 0, -9.81));
  pin::Data data(model);
  const pin::FrameIndex tip = model.getFrameId("panda_hand", pin::BODY);
  pin::Data::Matrix6x jacobian = pin::Data::Matrix6x::Zero(6, model.nv);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.nv);

  // The check that the numbers are the ones the Rust side compares with Pinocchio's.
  std::printf("Pinocchio %s, nq %d; tau = rnea(q, v, a) =", PINOCCHIO_VERSION, model.nq);
  Eigen::VectorXd tau = pin::rnea(model, data, q, v, a);
  for (int i = 0; i < tau.size(); ++i) std::printf(" %.6f", tau[i]);
  std::printf("\n");

  using Call = std::function<void()>;
  const std::vector<std::pair<const char *, Call>> cases = {
      {"forward_kinematics", [&] { pin::forwardKinematics(model, data, q); }},
      {"jacobian",
       [&] { pin::computeFrameJacobian(model, data, q, tip, pin::LOCAL_WORLD_ALIGNED, jacobian); }},
      {"rnea", [&] { pin::rnea(model, data, q, v, a); }},
      {"nonlinear_effects", [&] { pin::nonLinearEffects(model, data, q, v); }},
      {"gravity_torques", [&] { pin::computeGeneralizedGravity(model, data, q); }},
      {"crba", [&] { pin::crba(model, data, q); }},
      {"regressor", [&] { pin::computeJointTorqueRegressor(model, data, q, v, a); }},
      {"jdot_qdot",
       [&] {
         pin::forwardKinematics(model, data, q, v, zero);
         pin::getFrameClassicalAcceleration(model, data, tip, pin::LOCAL_WORLD_ALIGNED);
       }},
  };
  const int calls = 20000, samples = 15;
  std::printf("%-20s %9s %10s\n", "function", "best ns", "median ns");
  for (const auto &[name, call] : cases) {
    std::vector<double> ns;
    for (int s = 0; s < samples; ++s) {
      auto start = std::chrono::steady_clock::now();
      for (int k = 0; k < calls; ++k) call();
      std::chrono::duration<double, std::nano> took = std::chrono::steady_clock::now() - start;
      ns.push_back(took.count() / calls);
    }
    std::sort(ns.begin(), ns.end());
    std::printf("%-20s %9.0f %10.0f\n", name, ns.front(), ns[samples / 2]);
  }
  return 0;
}
