// Nanoseconds per call of Pinocchio's rnea, crba, computeGeneralizedGravity
// and aba on the model compare.py emits (joint frames, armature, limits).
//
//   bench MODEL_FILE      (built and run by scripts/pinocchio/run.sh)
//
// Method as rtarm's `cargo bench -p rtarm-tests --bench dynamics`: 64 random
// states within the joint limits (q̇ in ±3, q̈ in ±5) cycled through, the
// iteration count doubled until one run takes ≥ 20 ms, median of 11 runs.
// Prints JSON lines {"name":"rnea","ns_per_call":..}. First checks that τ and M
// at the state in the file match Pinocchio-from-Python (same model).

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Vec = Eigen::VectorXd;

// Keep the compiler from dropping a result (as std::hint::black_box).
static inline void escape(const void *p) { asm volatile("" : : "g"(p) : "memory"); }

static std::vector<double> numbers(std::istringstream &in) {
  std::vector<double> v;
  for (double x; in >> x;) v.push_back(x);
  return v;
}

int main(int argc, char **argv) {
  if (argc != 2) { std::fprintf(stderr, "usage: bench MODEL_FILE\n"); return 2; }
  std::ifstream file(argv[1]);
  pin::Model model;
  std::vector<double> armature, lo, hi;
  std::map<std::string, std::vector<double>> check;
  for (std::string line; std::getline(file, line);) {
    std::istringstream in(line);
    std::string key, kind;
    in >> key;
    if (key == "gravity") {
      auto g = numbers(in);
      model.gravity.linear() << g[0], g[1], g[2];
    } else if (key == "joint") {
      in >> kind;
      auto v = numbers(in);  // p(3) R(9) mass c(3) I(9) armature qmin qmax
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> rotation(&v[3]), inertia(&v[16]);
      pin::SE3 placement(Eigen::Matrix3d(rotation), Eigen::Vector3d(v[0], v[1], v[2]));
      auto parent = pin::JointIndex(model.njoints - 1);
      std::string name = "joint" + std::to_string(model.njoints);
      auto id = kind == "R" ? model.addJoint(parent, pin::JointModelRZ(), placement, name)
                            : model.addJoint(parent, pin::JointModelPZ(), placement, name);
      model.appendBodyToJoint(id, pin::Inertia(v[12], Eigen::Vector3d(v[13], v[14], v[15]),
                                               pin::Symmetric3(Eigen::Matrix3d(inertia))));
      armature.push_back(v[25]), lo.push_back(v[26]), hi.push_back(v[27]);
    } else if (key.rfind("check_", 0) == 0) {
      check[key.substr(6)] = numbers(in);
    }
  }
  const int n = model.nv;
  model.armature = Eigen::Map<Vec>(armature.data(), n);
  pin::Data data(model);

  // Same model as Python's: τ and M at the emitted state.
  Vec q = Eigen::Map<Vec>(check["q"].data(), n), qd = Eigen::Map<Vec>(check["qd"].data(), n),
      qdd = Eigen::Map<Vec>(check["qdd"].data(), n);
  double tau_err = (pin::rnea(model, data, q, qd, qdd) - Eigen::Map<Vec>(check["tau"].data(), n)).cwiseAbs().maxCoeff();
  pin::crba(model, data, q);
  data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
  double m_err = (data.M - Eigen::Map<Eigen::MatrixXd>(check["M"].data(), n, n)).cwiseAbs().maxCoeff();
  std::fprintf(stderr, "%s: %d joints; vs Python: max |dtau| %.1e, max |dM| %.1e\n", argv[1], n, tau_err, m_err);
  if (!(tau_err < 1e-9 && m_err < 1e-9)) return 1;

  constexpr int STATES = 64, RUNS = 11;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Vec> qs, qds, qdds, taus;
  for (int k = 0; k < STATES; ++k) {
    Vec a(n), b(n), c(n);
    for (int i = 0; i < n; ++i) a[i] = lo[i] + unit(rng) * (hi[i] - lo[i]);
    for (int i = 0; i < n; ++i) b[i] = -3.0 + 6.0 * unit(rng);
    for (int i = 0; i < n; ++i) c[i] = -5.0 + 10.0 * unit(rng);
    qs.push_back(a), qds.push_back(b), qdds.push_back(c);
    taus.push_back(pin::rnea(model, data, a, b, c));
  }

  auto ns_per_call = [&](auto &&f) {
    using clock = std::chrono::steady_clock;
    auto run = [&](long iterations) {
      auto start = clock::now();
      for (long i = 0; i < iterations; ++i) f(i % STATES);
      return std::chrono::duration<double, std::nano>(clock::now() - start).count();
    };
    long iterations = 64;
    while (run(iterations) < 20e6) iterations *= 2;
    std::vector<double> samples;
    for (int r = 0; r < RUNS; ++r) samples.push_back(run(iterations) / iterations);
    std::sort(samples.begin(), samples.end());
    return samples[RUNS / 2];
  };

  std::vector<std::pair<const char *, double>> results = {
      {"rnea", ns_per_call([&](int k) { escape(pin::rnea(model, data, qs[k], qds[k], qdds[k]).data()); })},
      {"crba", ns_per_call([&](int k) { escape(pin::crba(model, data, qs[k]).data()); })},
      {"computeGeneralizedGravity",
       ns_per_call([&](int k) { escape(pin::computeGeneralizedGravity(model, data, qs[k]).data()); })},
      {"aba", ns_per_call([&](int k) { escape(pin::aba(model, data, qs[k], qds[k], taus[k]).data()); })},
  };
  for (auto &[name, ns] : results) std::printf("{\"name\":\"%s\",\"ns_per_call\":%.1f}\n", name, ns);
  return 0;
}
