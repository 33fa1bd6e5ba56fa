// xpdcs-dynamics against Pinocchio in one process, on the same states: CRBA, RNEA and ABA.
//
// Both sides run one algorithm over a batch of 1024 states per call, xpdcs through its C ABI
// (src/lib.rs), Pinocchio inlined from its headers; the two alternate, so that a slow moment
// of this shared machine falls on both. Prints the median time per call of each and the
// median of the per-round ratios (xpdcs time / Pinocchio time; below 1 is faster).
// Before timing, it checks that both give the same M, tau and qdd to 1e-9.
//
// Build and run with ./run.sh, which has Pinocchio parse each URDF (urdf_to_text.cpp).

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

extern "C" {
struct Pair;
Pair *xpdcs_load(const char *path);
size_t xpdcs_dof(const Pair *pair);
void xpdcs_gravity(const Pair *pair, double *g);
void xpdcs_mass_matrix(Pair *pair, const double *q, double *m);
double xpdcs_batch(Pair *pair, int algorithm, size_t count, const double *q, const double *qd,
                   const double *u);
}

namespace {

constexpr int kStates = 1024;
constexpr int kRounds = 301;
enum Algorithm { kCrba = 0, kRnea = 1, kAba = 2 };
const char *kNames[] = {"crba", "rnea", "aba"};

using pinocchio::Convention;

// Pinocchio's configuration of joint angles: a continuous joint is (cos, sin).
Eigen::VectorXd pinocchio_q(const pinocchio::Model &model, const double *angles) {
  Eigen::VectorXd q(model.nq);
  for (pinocchio::JointIndex j = 1; j < model.joints.size(); ++j) {
    const auto &joint = model.joints[j];
    const double angle = angles[joint.idx_v()];
    if (joint.nq() == 2) {
      q[joint.idx_q()] = std::cos(angle);
      q[joint.idx_q() + 1] = std::sin(angle);
    } else {
      q[joint.idx_q()] = angle;
    }
  }
  return q;
}

struct States {
  std::vector<double> q, qd, u;             // n per state, for xpdcs
  std::vector<Eigen::VectorXd> pq, pqd, pu;  // Pinocchio's
};

States make_states(const pinocchio::Model &model, size_t n) {
  std::mt19937_64 rng(1990);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI), rate(-2.0, 2.0);
  States s;
  for (int k = 0; k < kStates; ++k) {
    for (size_t i = 0; i < n; ++i) {
      s.q.push_back(angle(rng));
      s.qd.push_back(rate(rng));
      s.u.push_back(rate(rng));
    }
    s.pq.push_back(pinocchio_q(model, &s.q[k * n]));
    s.pqd.push_back(Eigen::Map<const Eigen::VectorXd>(&s.qd[k * n], n));
    s.pu.push_back(Eigen::Map<const Eigen::VectorXd>(&s.u[k * n], n));
  }
  return s;
}

// One batch on Pinocchio's side, not inlined into the timing loop (as xpdcs's is not).
__attribute__((noinline)) double pinocchio_batch(const pinocchio::Model &model,
                                                 pinocchio::Data &data, int algorithm,
                                                 Convention convention, const States &s) {
  double checksum = 0.0;
  for (int k = 0; k < kStates; ++k) {
    switch (algorithm) {
      case kCrba:
        checksum += pinocchio::crba(model, data, s.pq[k], convention)(0, 0);
        break;
      case kRnea:
        checksum += pinocchio::rnea(model, data, s.pq[k], s.pqd[k], s.pu[k])[0];
        break;
      case kAba:
        checksum += pinocchio::aba(model, data, s.pq[k], s.pqd[k], s.pu[k], convention)[0];
        break;
    }
  }
  return checksum;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

template <typename F>
double seconds(F &&f, volatile double &sink) {
  const auto start = std::chrono::steady_clock::now();
  sink = sink + f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// The largest difference between the two sides over the first states, or a message.
bool agree(const pinocchio::Model &model, pinocchio::Data &data, Pair *pair, const States &s,
           size_t n) {
  double worst = 0.0;
  std::vector<double> m(n * n);
  for (int k = 0; k < 64; ++k) {
    xpdcs_mass_matrix(pair, &s.q[k * n], m.data());
    Eigen::MatrixXd pm = pinocchio::crba(model, data, s.pq[k]);
    pm.triangularView<Eigen::StrictlyLower>() = pm.transpose().triangularView<Eigen::StrictlyLower>();
    worst = std::max(worst, (Eigen::Map<Eigen::MatrixXd>(m.data(), n, n) - pm).cwiseAbs().maxCoeff());
    for (int algorithm : {kRnea, kAba}) {
      // A batch of one state returns its first output; compare that.
      const double ours = xpdcs_batch(pair, algorithm, 1, &s.q[k * n], &s.qd[k * n], &s.u[k * n]);
      const double theirs =
          algorithm == kRnea ? pinocchio::rnea(model, data, s.pq[k], s.pqd[k], s.pu[k])[0]
                             : pinocchio::aba(model, data, s.pq[k], s.pqd[k], s.pu[k])[0];
      worst = std::max(worst, std::abs(ours - theirs) / std::max(1.0, std::abs(theirs)));
    }
  }
  std::printf("  largest difference from Pinocchio over 64 states: %.1e\n", worst);
  return worst < 1e-9;
}

}  // namespace

int main(int argc, char **argv) {
  if (argc < 3 || argc % 2 == 0) {
    std::fprintf(stderr, "usage: %s ROBOT.urdf MODEL.txt [ROBOT.urdf MODEL.txt...]\n", argv[0]);
    return 2;
  }
  volatile double sink = 0.0;
  int status = 0;
  for (int r = 1; r + 1 < argc; r += 2) {
    Pair *pair = xpdcs_load(argv[r]);
    if (pair == nullptr) return 2;
    pinocchio::Model model;
    model.loadFromText(argv[r + 1]);
    // Both sides under the same gravity (Pinocchio's default is 9.81, xpdcs's 9.80665).
    Eigen::Vector3d g;
    xpdcs_gravity(pair, g.data());
    model.gravity.linear(g);
    pinocchio::Data data(model);
    const size_t n = xpdcs_dof(pair);
    if (static_cast<size_t>(model.nv) != n) {
      std::fprintf(stderr, "%s: xpdcs has %zu DoF, Pinocchio %d\n", argv[r], n, model.nv);
      return 1;
    }
    std::printf("%s (%zu DoF), %d states per call, %d rounds\n", argv[r], n, kStates, kRounds);
    const States s = make_states(model, n);
    if (!agree(model, data, pair, s, n)) status = 1;
    std::printf("  %-5s %12s %12s %12s %10s %10s\n", "", "xpdcs ns", "pin LOCAL ns",
                "pin WORLD ns", "ratio L", "ratio W");
    for (int algorithm : {kCrba, kRnea, kAba}) {
      // RNEA has no convention argument; its WORLD column repeats the same call.
      std::vector<double> ours, local, world, ratio_local, ratio_world;
      for (int round = 0; round < kRounds; ++round) {
        const double a = seconds(
            [&] { return xpdcs_batch(pair, algorithm, kStates, s.q.data(), s.qd.data(), s.u.data()); },
            sink);
        const double b = seconds(
            [&] { return pinocchio_batch(model, data, algorithm, Convention::LOCAL, s); }, sink);
        const double c = seconds(
            [&] { return pinocchio_batch(model, data, algorithm, Convention::WORLD, s); }, sink);
        ours.push_back(a);
        local.push_back(b);
        world.push_back(c);
        ratio_local.push_back(a / b);
        ratio_world.push_back(a / c);
      }
      const double per_call = 1e9 / kStates;
      std::printf("  %-5s %12.1f %12.1f %12.1f %10.2f %10.2f\n", kNames[algorithm],
                  median(ours) * per_call, median(local) * per_call, median(world) * per_call,
                  median(ratio_local), median(ratio_world));
    }
  }
  return status;
}
