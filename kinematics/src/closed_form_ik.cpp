#include "kinematics/closed_form_ik.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "kinematics/forward.hpp"

namespace kinematics {

std::string_view to_string(ShoulderBranch branch) {
  return branch == ShoulderBranch::Front ? "front" : "back";
}

std::string_view to_string(ElbowBranch branch) {
  return branch == ElbowBranch::Up ? "up" : "down";
}

ClosedFormIk::ClosedFormIk(const Robot& robot) : geometry_(robot.geometry), limits_(robot.limits) {}

namespace {

// Points closer than this (relative to the arm's size) to an axis leave the
// angle about that axis free.
constexpr double kAxisEpsilon = 1e-12;
// cos of the elbow angle may exceed 1 by round-off for a stretched arm.
constexpr double kCosineSlack = 1e-12;

// A point of the arm's vertical plane as a complex number r + i h (r along the
// q1 direction, h up, origin on joint 2's axis). Plain doubles rather than
// std::complex: its multiplication carries NaN-recovery code that would cost
// more than the rest of the solution.
struct Planar {
  double r = 0.0;
  double h = 0.0;
};

Planar times(Planar a, Planar b) {
  return {a.r * b.r - a.h * b.h, a.r * b.h + a.h * b.r};
}
// sqrt rather than std::hypot: robot lengths neither overflow nor underflow, and
// hypot's care costs more than the rest of a branch.
double norm(Planar a) {
  return std::sqrt(a.r * a.r + a.h * a.h);
}
double arg(Planar a) {
  return std::atan2(a.h, a.r);
}

// Equation (3) in the plane reads
//   r + i h = e^{-i q2} (l2 + c e^{-i q3}),   c = -i l3 + l4 e^{-i q4},
// so for a fixed c the shoulder and elbow form a two-link arm (l2, |c|).
struct TwoLinkBranch {
  double q2 = 0.0;
  double q3 = 0.0;
  bool elbow_up = false;
};

// The triangle shoulder - elbow - wrist of the two-link arm (l2, |c|) for a
// wrist at `distance`: cos and sin of the elbow's bend, the bend, and the
// angle at the shoulder between the wrist and the upper arm (arg of `reach`,
// below, for the elbow with sign +1; the other elbow's reach is its conjugate).
struct Triangle {
  double cosine = 1.0;
  double sine = 0.0;
  double bend = 0.0;
  double reach_arg = 0.0;
};

// False if a wrist at `distance` is out of reach, or the rest of the arm is a
// point (link <= epsilon: q3 would be free).
bool solve_triangle(double l2, double link, double distance, double epsilon, Triangle& t) {
  if (link <= epsilon) {
    return false;
  }
  double cosine = (distance * distance - l2 * l2 - link * link) / (2.0 * l2 * link);
  if (std::abs(cosine) > 1.0 + kCosineSlack) {
    return false;
  }
  cosine = std::clamp(cosine, -1.0, 1.0);
  t.cosine = cosine;
  t.sine = std::sqrt(1.0 - cosine * cosine);
  t.bend = std::acos(cosine);
  t.reach_arg = std::atan2(link * t.sine, l2 + link * cosine);
  return true;
}

// Both elbow solutions of w = e^{-i q2} (l2 + c e^{-i q3}) for the triangle of
// |w|; `w_arg` is arg(w). q2 comes unwrapped (normalize_to_limits wraps it).
void solve_two_link(double l2, double link, double arg_c, const Triangle& t, Planar w, double w_arg,
                    double distance, double seed_q2, double epsilon, std::array<TwoLinkBranch, 2>& out) {
  for (std::size_t k = 0; k < 2; ++k) {
    const double sign = k == 0 ? 1.0 : -1.0;
    TwoLinkBranch& branch = out[k];
    branch.q3 = arg_c - sign * t.bend;
    // With q3 = arg(c) - sign * bend, c e^{-i q3} = |c| e^{i sign bend}.
    const Planar reach{l2 + link * t.cosine, link * sign * t.sine};
    // e^{-i q2} = w / reach, so q2 = arg(reach) - arg(w); the elbows' reaches
    // are conjugates, so one atan2 serves both.
    branch.q2 = distance <= epsilon ? seed_q2 : sign * t.reach_arg - w_arg;
    // The elbow point is l2 e^{-i q2} = l2 w / reach (here scaled by |reach|^2 > 0); it is "up"
    // when above the shoulder-wrist line in the vertical plane, whatever way the plane's r axis
    // points.
    const Planar elbow = distance <= epsilon
                             ? Planar{l2 * std::cos(seed_q2), -l2 * std::sin(seed_q2)}
                             : times(Planar{l2 * reach.r, -l2 * reach.h}, w);
    const double cross = w.r * elbow.h - w.h * elbow.r;
    branch.elbow_up = (w.r >= 0.0 ? cross : -cross) > 0.0;
  }
}

// The q4 for a position-only target: the seed's q4 when it lets the wrist-to-
// tool link L(q4) = |c(q4)| span the distance d, else the nearest q4 that does.
bool choose_q4(const ArmGeometry& g, double distance, double seed_q4, double& q4) {
  const double l3 = g.forearm;
  const double l4 = g.tool;
  const double slack = kCosineSlack * g.max_reach();
  const double lo = std::max(std::abs(distance - g.upper_arm), std::abs(l3 - l4));
  const double hi = std::min(distance + g.upper_arm, l3 + l4);
  if (lo > hi + slack) {
    return false;
  }
  q4 = seed_q4;
  if (l4 <= 0.0) {
    return true;
  }
  const double seed_link =
      std::sqrt(std::max(0.0, l3 * l3 + l4 * l4 + 2.0 * l3 * l4 * std::sin(seed_q4)));
  if (seed_link >= lo && seed_link <= hi) {
    return true;
  }
  const double link = std::clamp(seed_link, std::min(lo, hi), hi);
  const double sine = std::clamp((link * link - l3 * l3 - l4 * l4) / (2.0 * l3 * l4), -1.0, 1.0);
  const double a = std::asin(sine);
  const double b = kPi - a;
  q4 = std::abs(wrap_angle(a - seed_q4)) <= std::abs(wrap_angle(b - seed_q4)) ? a : b;
  return true;
}

// Over q1..q4: every branch keeps the seed's q5.
double seed_distance(const JointVector& q, const JointVector& seed) {
  double sum = 0.0;
  for (int i = 0; i < 4; ++i) {
    const double d = wrap_angle(q[i] - seed[i]);
    sum += d * d;
  }
  return sum;
}

bool finite_target(const IkTarget& target) {
  return target.position.allFinite() && (!target.pitch || std::isfinite(*target.pitch));
}

// Every branch; the FK check of each branch only when asked (solve() checks
// just the branch it returns).
ClosedFormSolutions solve_branches(const ArmGeometry& g, const JointLimitTable& limits,
                                   const IkTarget& target, const JointVector& seed,
                                   bool with_errors) {
  ClosedFormSolutions result;
  if (!finite_target(target) || !seed.allFinite()) {
    result.status = IkStatus::InvalidTarget;
    return result;
  }
  const double epsilon = kAxisEpsilon * g.max_reach();
  const Position& p = target.position;
  const double radial = std::sqrt(p.x() * p.x() + p.y() * p.y());
  const double height = p.z() + g.base_offset;
  const double facing = radial <= epsilon ? seed[0] : std::atan2(p.y(), p.x());

  double q4 = seed[3];
  Planar c;
  Planar tool;  // l4 e^{-i pitch}: wrist point to tool point
  if (target.pitch) {
    c = Planar{0.0, -g.forearm};
    tool = Planar{g.tool * std::cos(*target.pitch), -g.tool * std::sin(*target.pitch)};
  } else {
    if (!choose_q4(g, std::sqrt(radial * radial + height * height), seed[3], q4)) {
      result.status = IkStatus::Unreachable;
      return result;
    }
    c = Planar{g.tool * std::cos(q4), -(g.forearm + g.tool * std::sin(q4))};
  }
  const double link = norm(c);
  const double arg_c =
      c.r == 0.0 ? (c.h < 0.0 ? -kPi / 2.0 : kPi / 2.0) : arg(c);  // pitch targets: -pi/2

  // A position-only target has no tool offset in the plane: the back
  // shoulder's wrist point mirrors the front's (-r, h), so it has the same
  // triangle and arg(w_back) = pi - arg(w_front) (mod 2 pi).
  Triangle triangle;
  bool have_triangle = false;
  double front_w_arg = 0.0;
  for (const ShoulderBranch shoulder : {ShoulderBranch::Front, ShoulderBranch::Back}) {
    const bool front = shoulder == ShoulderBranch::Front;
    const double q1 = front ? facing : facing + kPi;
    const Planar w{(front ? radial : -radial) - tool.r, height - tool.h};
    const double distance = norm(w);
    const bool mirrored = !front && !target.pitch;
    if (!mirrored) {
      have_triangle = solve_triangle(g.upper_arm, link, distance, epsilon, triangle);
    }
    if (!have_triangle) {
      continue;
    }
    double w_arg = 0.0;
    if (distance > epsilon) {
      w_arg = mirrored ? kPi - front_w_arg : arg(w);
    }
    if (front) {
      front_w_arg = w_arg;
    }
    std::array<TwoLinkBranch, 2> elbows;
    solve_two_link(g.upper_arm, link, arg_c, triangle, w, w_arg, distance, seed[1], epsilon, elbows);
    for (const TwoLinkBranch& elbow : elbows) {
      IkBranch& branch = result.storage[static_cast<std::size_t>(result.count++)];
      branch.shoulder = shoulder;
      branch.elbow = elbow.elbow_up ? ElbowBranch::Up : ElbowBranch::Down;
      const double branch_q4 = target.pitch ? *target.pitch - elbow.q2 - elbow.q3 : q4;
      branch.joints << q1, elbow.q2, elbow.q3, branch_q4, seed[4];
      branch.within_limits = normalize_to_limits(limits, branch.joints);
      if (with_errors) {
        ik_errors(g, target, branch.joints, branch.position_error, branch.pitch_error);
      }
    }
  }

  if (result.count == 0) {
    result.status = IkStatus::Unreachable;
  } else {
    const auto branches = result.branches();
    const bool any_within = std::any_of(branches.begin(), branches.end(),
                                        [](const IkBranch& b) { return b.within_limits; });
    result.status = any_within ? IkStatus::Ok : IkStatus::OutsideJointLimits;
  }
  return result;
}

}  // namespace

ClosedFormSolutions ClosedFormIk::solve_all(const IkTarget& target, const JointVector& seed) const {
  return solve_branches(geometry_, limits_, target, seed, true);
}

IkResult ClosedFormIk::solve(const IkTarget& target, const JointVector& seed) const {
  const ClosedFormSolutions all = solve_branches(geometry_, limits_, target, seed, false);
  IkResult result;
  result.status = all.status;
  result.joints = seed.allFinite() ? seed : JointVector::Zero();
  if (all.count == 0) {
    if (target.position.allFinite()) {
      ik_errors(geometry_, target, result.joints, result.position_error, result.pitch_error);
    }
    return result;
  }
  const bool want_within = all.status == IkStatus::Ok;
  const auto branches = all.branches();
  std::size_t best = 0;
  double best_distance = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < branches.size(); ++i) {
    if (want_within && !branches[i].within_limits) {
      continue;
    }
    const double distance = seed_distance(branches[i].joints, seed);
    if (distance < best_distance) {
      best_distance = distance;
      best = i;
    }
  }
  result.joints = branches[best].joints;
  ik_errors(geometry_, target, result.joints, result.position_error, result.pitch_error);
  return result;
}

}  // namespace kinematics
