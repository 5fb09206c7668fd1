#include "calib/spheres/sphere_matching.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <glog/logging.h>

#include "calib/core/stats.h"

namespace mmcal {
namespace {

// Candidates of the best size kept for the ambiguity check (beyond this the
// set is hopelessly symmetric anyway).
constexpr size_t kMaxStoredCandidates = 256;

Eigen::MatrixXd DistanceMatrix(const std::vector<Eigen::Vector3d>& p) {
  const int n = static_cast<int>(p.size());
  Eigen::MatrixXd d(n, n);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < n; ++k) d(i, k) = (p[i] - p[k]).norm();
  return d;
}

double SigmaOf(const SphereCentreSet& s, int i) {
  return s.sigmas_m.empty() ? 0.0 : s.sigmas_m[i];
}

// A candidate correspondence: a_to_b[i] = j or -1, with its Horn fit.
struct Correspondence {
  std::vector<int> a_to_b;
  int num_pairs = 0;
  HornResult horn;
};

// The interpretation tree over a's centres.
class CorrespondenceSearch {
 public:
  CorrespondenceSearch(const SphereCentreSet& a, const SphereCentreSet& b,
                       const SphereMatchingOptions& options, int required)
      : a_(a),
        b_(b),
        options_(options),
        required_(required),
        da_(DistanceMatrix(a.centres)),
        db_(DistanceMatrix(b.centres)),
        a_to_b_(a.centres.size(), -1),
        used_b_(b.centres.size(), false) {}

  void Run() { Recurse(0, 0); }

  bool exhausted() const { return exhausted_; }
  long nodes() const { return nodes_; }
  int best_size() const { return best_size_; }
  int largest_consistent() const { return largest_consistent_; }
  int num_best() const { return num_best_; }
  std::vector<Correspondence>& candidates() { return candidates_; }
  // Why the last rejected candidate of the largest size failed Horn.
  const std::string& horn_failure() const { return horn_failure_; }

 private:
  double DistanceTolerance(int i, int k, int j, int l) const {
    const double s2 = std::pow(SigmaOf(a_, i), 2) +
                      std::pow(SigmaOf(a_, k), 2) +
                      std::pow(SigmaOf(b_, j), 2) + std::pow(SigmaOf(b_, l), 2);
    return std::max(options_.distance_tolerance_m,
                    options_.distance_k_sigma * std::sqrt(s2));
  }

  bool Consistent(int i, int j) const {
    for (int k = 0; k < i; ++k) {
      const int l = a_to_b_[k];
      if (l < 0) continue;
      if (std::abs(da_(i, k) - db_(j, l)) > DistanceTolerance(i, k, j, l))
        return false;
    }
    return true;
  }

  void Leaf(int num_pairs) {
    largest_consistent_ = std::max(largest_consistent_, num_pairs);
    if (num_pairs < required_ || num_pairs < best_size_) return;
    Correspondence c;
    c.a_to_b = a_to_b_;
    c.num_pairs = num_pairs;
    std::vector<Eigen::Vector3d> pa, pb;
    std::vector<double> limits;
    for (size_t i = 0; i < a_to_b_.size(); ++i) {
      const int j = a_to_b_[i];
      if (j < 0) continue;
      pa.push_back(a_.centres[i]);
      pb.push_back(b_.centres[j]);
      const double s = std::hypot(SigmaOf(a_, i), SigmaOf(b_, j));
      limits.push_back(std::max(options_.max_pair_residual_m,
                                options_.distance_k_sigma * s));
    }
    c.horn = AbsoluteOrientation(pa, pb, options_.horn);
    if (!c.horn.ok) {
      horn_failure_ = c.horn.message;
      return;
    }
    for (size_t p = 0; p < limits.size(); ++p) {
      if (c.horn.residuals[p] > limits[p]) {  // e.g. a mirror image
        std::ostringstream s;
        s << "the distance-consistent assignment does not fit a rigid "
             "motion (residual "
          << c.horn.residuals[p] << " m > " << limits[p]
          << " m; a mirror image?)";
        horn_failure_ = s.str();
        return;
      }
    }
    if (num_pairs > best_size_) {
      best_size_ = num_pairs;
      candidates_.clear();
      num_best_ = 0;
    }
    ++num_best_;
    if (candidates_.size() < kMaxStoredCandidates)
      candidates_.push_back(std::move(c));
  }

  void Recurse(int i, int num_pairs) {
    if (exhausted_) return;
    if (++nodes_ > options_.max_search_nodes) {
      exhausted_ = true;
      return;
    }
    const int n = static_cast<int>(a_to_b_.size());
    if (i == n) {
      Leaf(num_pairs);
      return;
    }
    // Bound: the remaining centres cannot reach the size needed.
    if (num_pairs + (n - i) < std::max(required_, best_size_)) return;
    for (int j = 0; j < static_cast<int>(used_b_.size()); ++j) {
      if (used_b_[j] || !Consistent(i, j)) continue;
      a_to_b_[i] = j;
      used_b_[j] = true;
      Recurse(i + 1, num_pairs + 1);
      used_b_[j] = false;
      a_to_b_[i] = -1;
    }
    Recurse(i + 1, num_pairs);
  }

  const SphereCentreSet& a_;
  const SphereCentreSet& b_;
  const SphereMatchingOptions& options_;
  const int required_;
  const Eigen::MatrixXd da_, db_;
  std::vector<int> a_to_b_;
  std::vector<bool> used_b_;
  std::vector<Correspondence> candidates_;
  int best_size_ = 0;
  int num_best_ = 0;
  int largest_consistent_ = 0;
  long nodes_ = 0;
  bool exhausted_ = false;
  std::string horn_failure_;
};

// Labels the matched pairs of a candidate with tape ids.
struct Labelling {
  std::vector<int> ids;  // per pair (candidate order), -1: none
  int num_labelled = 0;
  double rms_m = kInf;  // of (a-side distance - tape) over labelled edges
  int num_edges = 0;    // tape edges used
  bool unique = false;  // no other labelling as large fits as well
  bool exhausted = false;
};

class TapeSearch {
 public:
  TapeSearch(const std::vector<Eigen::Vector3d>& pa,
             const std::vector<Eigen::Vector3d>& pb,
             const std::vector<double>& sa, const std::vector<double>& sb,
             const BallTape& tape, const SphereMatchingOptions& options)
      : sa_(sa),
        sb_(sb),
        options_(options),
        da_(DistanceMatrix(pa)),
        db_(DistanceMatrix(pb)),
        tape_d_(Eigen::MatrixXd::Constant(tape.num_balls, tape.num_balls, -1)),
        tape_s_(Eigen::MatrixXd::Zero(tape.num_balls, tape.num_balls)),
        ids_(pa.size(), -1),
        used_(tape.num_balls, false) {
    for (const TapeDistance& t : tape.distances) {
      tape_d_(t.ball_i, t.ball_j) = tape_d_(t.ball_j, t.ball_i) = t.distance_m;
      tape_s_(t.ball_i, t.ball_j) = tape_s_(t.ball_j, t.ball_i) = t.sigma_m;
    }
  }

  Labelling Run() {
    Recurse(0, 0, 0.0, 0);
    Labelling out;
    out.exhausted = exhausted_;
    if (solutions_.empty()) return out;
    std::sort(solutions_.begin(), solutions_.end(),
              [](const Solution& x, const Solution& y) {
                if (x.num_labelled != y.num_labelled)
                  return x.num_labelled > y.num_labelled;
                return x.rms < y.rms;
              });
    const Solution& best = solutions_.front();
    out.ids = best.ids;
    out.num_labelled = best.num_labelled;
    out.rms_m = best.rms;
    out.num_edges = best.num_edges;
    out.unique = !exhausted_;
    for (size_t k = 1; k < solutions_.size(); ++k) {
      const Solution& other = solutions_[k];
      if (other.num_labelled < best.num_labelled) break;
      if (other.ids == best.ids) continue;
      if (other.rms <= options_.ambiguity_rms_ratio * best.rms +
                           options_.ambiguity_rms_floor_m) {
        out.unique = false;
      }
    }
    return out;
  }

 private:
  struct Solution {
    std::vector<int> ids;
    int num_labelled = 0;
    double rms = kInf;
    int num_edges = 0;
  };

  double Tolerance(int p, int q, int lp, int lq, bool b_side) const {
    const std::vector<double>& s = b_side ? sb_ : sa_;
    const double sp = s.empty() ? 0.0 : s[p];
    const double sq = s.empty() ? 0.0 : s[q];
    const double st = tape_s_(lp, lq);
    return std::max(
        options_.tape_tolerance_m,
        options_.distance_k_sigma * std::sqrt(sp * sp + sq * sq + st * st));
  }

  // Adds the squared errors of pair p labelled l against the labelled pairs
  // before it; false when a tape distance disagrees.
  bool Consistent(int p, int l, double* sum2, int* edges) const {
    for (int q = 0; q < p; ++q) {
      const int m = ids_[q];
      if (m < 0 || tape_d_(l, m) < 0) continue;
      const double t = tape_d_(l, m);
      const double ea = da_(p, q) - t;
      const double eb = db_(p, q) - t;
      if (std::abs(ea) > Tolerance(p, q, l, m, false) ||
          std::abs(eb) > Tolerance(p, q, l, m, true))
        return false;
      *sum2 += ea * ea;
      ++*edges;
    }
    return true;
  }

  void Recurse(int p, int num_labelled, double sum2, int edges) {
    if (exhausted_) return;
    if (++nodes_ > options_.max_search_nodes) {
      exhausted_ = true;
      return;
    }
    const int n = static_cast<int>(ids_.size());
    if (p == n) {
      if (num_labelled < best_size_) return;
      best_size_ = std::max(best_size_, num_labelled);
      Solution s;
      s.ids = ids_;
      s.num_labelled = num_labelled;
      s.num_edges = edges;
      s.rms = edges > 0 ? std::sqrt(sum2 / edges) : 0.0;
      if (solutions_.size() < kMaxStoredCandidates) solutions_.push_back(s);
      return;
    }
    if (num_labelled + (n - p) < best_size_) return;
    for (int l = 0; l < static_cast<int>(used_.size()); ++l) {
      if (used_[l]) continue;
      double s2 = sum2;
      int e = edges;
      if (!Consistent(p, l, &s2, &e)) continue;
      ids_[p] = l;
      used_[l] = true;
      Recurse(p + 1, num_labelled + 1, s2, e);
      used_[l] = false;
      ids_[p] = -1;
    }
    // Leave pair p unlabelled (at most max_unmatched pairs).
    if ((p - num_labelled) + 1 <= options_.max_unmatched)
      Recurse(p + 1, num_labelled, sum2, edges);
  }

  const std::vector<double> sa_, sb_;
  const SphereMatchingOptions& options_;
  const Eigen::MatrixXd da_, db_;
  Eigen::MatrixXd tape_d_, tape_s_;  // -1: not measured
  std::vector<int> ids_;
  std::vector<bool> used_;
  std::vector<Solution> solutions_;
  int best_size_ = 0;
  long nodes_ = 0;
  bool exhausted_ = false;
};

Labelling LabelCandidate(const Correspondence& c, const SphereCentreSet& a,
                         const SphereCentreSet& b, const BallTape& tape,
                         const SphereMatchingOptions& options) {
  std::vector<Eigen::Vector3d> pa, pb;
  std::vector<double> sa, sb;
  for (size_t i = 0; i < c.a_to_b.size(); ++i) {
    const int j = c.a_to_b[i];
    if (j < 0) continue;
    pa.push_back(a.centres[i]);
    pb.push_back(b.centres[j]);
    if (!a.sigmas_m.empty()) sa.push_back(a.sigmas_m[i]);
    if (!b.sigmas_m.empty()) sb.push_back(b.sigmas_m[j]);
  }
  return TapeSearch(pa, pb, sa, sb, tape, options).Run();
}

// Programmer errors: sigma vectors of the wrong size, tape ids out of range
// (the dataset reader validates the file).
void CheckMatchingInput(const SphereCentreSet& a, const SphereCentreSet& b,
                        const BallTape* tape) {
  CHECK(a.sigmas_m.empty() || a.sigmas_m.size() == a.centres.size());
  CHECK(b.sigmas_m.empty() || b.sigmas_m.size() == b.centres.size());
  if (tape) {
    CHECK_GE(tape->num_balls, 0);
    for (const TapeDistance& t : tape->distances) {
      CHECK(t.ball_i >= 0 && t.ball_i < tape->num_balls) << t.ball_i;
      CHECK(t.ball_j >= 0 && t.ball_j < tape->num_balls) << t.ball_j;
    }
  }
}

// Which centre of which set (or its sigma) is not finite; "" when all are.
std::string NonFiniteCentre(const SphereCentreSet& a,
                            const SphereCentreSet& b) {
  for (int side = 0; side < 2; ++side) {
    const SphereCentreSet& s = side == 0 ? a : b;
    for (size_t i = 0; i < s.centres.size(); ++i) {
      if (!s.centres[i].allFinite() ||
          (!s.sigmas_m.empty() && !(s.sigmas_m[i] >= 0))) {
        std::ostringstream m;
        m << "centre " << i << " of set " << (side == 0 ? "a" : "b")
          << " (or its sigma) is not finite";
        return m.str();
      }
    }
  }
  return "";
}

// *required: the pairs an assignment needs (all of the larger set but
// max_unmatched, at least min_pairs). Returns why sets of these sizes
// cannot be matched, "" when they can.
std::string SizeProblem(int na, int nb, const SphereMatchingOptions& options,
                        int* required) {
  std::ostringstream s;
  if (na < options.min_pairs || nb < options.min_pairs) {
    s << "too few spheres to match: " << na << " in set a and " << nb
      << " in set b, at least " << options.min_pairs << " needed on each side";
    return s.str();
  }
  *required =
      std::max(options.min_pairs, std::max(na, nb) - options.max_unmatched);
  if (*required > std::min(na, nb)) {
    s << "the sets differ by more than max_unmatched = "
      << options.max_unmatched << " spheres (" << na << " in a, " << nb
      << " in b)";
  }
  return s.str();
}

// Why a completed search left no candidate: Horn rejected the
// distance-consistent assignments, or no consistent subset is large
// enough (its size found by a relaxed search, for the message).
std::string NoCandidateMessage(const CorrespondenceSearch& search,
                               const SphereCentreSet& a,
                               const SphereCentreSet& b,
                               const SphereMatchingOptions& options,
                               int required) {
  const int na = static_cast<int>(a.centres.size());
  const int nb = static_cast<int>(b.centres.size());
  std::ostringstream s;
  if (!search.horn_failure().empty() &&
      search.largest_consistent() >= required) {
    s << "no valid correspondence: " << search.horn_failure();
  } else {
    SphereMatchingOptions relaxed = options;
    relaxed.max_unmatched = std::max(na, nb);
    CorrespondenceSearch any(a, b, relaxed, 0);
    any.Run();
    s << "the sets cannot be matched: the largest set of pairwise "
         "distances that agree within tolerance has "
      << any.largest_consistent() << " spheres, " << required << " needed ("
      << na << " in a, " << nb << " in b, at most " << options.max_unmatched
      << " unmatched per side)";
  }
  return s.str();
}

// The contenders (indices into candidates, sorted by Horn RMS): the best
// and its rivals, other assignments of the best size that fit nearly as
// well.
std::vector<int> Contenders(const std::vector<Correspondence>& candidates,
                            const SphereMatchingOptions& options) {
  auto is_rival = [&](const Correspondence& best, const Correspondence& other) {
    return other.horn.rms <= options.ambiguity_rms_ratio * best.horn.rms +
                                 options.ambiguity_rms_floor_m;
  };
  std::vector<int> contenders = {0};
  for (size_t k = 1; k < candidates.size(); ++k)
    if (is_rival(candidates[0], candidates[k]))
      contenders.push_back(static_cast<int>(k));
  return contenders;
}

// The tape labels each contender (into (*labels)[k]); those it labels
// worse are dropped and, among equally many labels, those whose tape fit
// is clearly worse. Returns the contenders kept, best tape fit first.
std::vector<int> TapeContenders(const std::vector<int>& contenders,
                                const std::vector<Correspondence>& candidates,
                                const SphereCentreSet& a,
                                const SphereCentreSet& b, const BallTape& tape,
                                const SphereMatchingOptions& options,
                                std::vector<Labelling>* labels) {
  std::vector<Labelling>& l = *labels;
  int best_labelled = -1;
  for (int k : contenders) {
    l[k] = LabelCandidate(candidates[k], a, b, tape, options);
    best_labelled = std::max(best_labelled, l[k].num_labelled);
  }
  std::vector<int> kept;
  for (int k : contenders)
    if (l[k].num_labelled == best_labelled) kept.push_back(k);
  if (kept.size() > 1) {
    std::sort(kept.begin(), kept.end(),
              [&](int x, int y) { return l[x].rms_m < l[y].rms_m; });
    std::vector<int> close = {kept[0]};
    for (size_t q = 1; q < kept.size(); ++q) {
      if (l[kept[q]].rms_m <= options.ambiguity_rms_ratio * l[kept[0]].rms_m +
                                  options.ambiguity_rms_floor_m)
        close.push_back(kept[q]);
    }
    kept = close;
  }
  return kept;
}

// The chosen assignment into the result: its Horn fit, the pairs (with
// their tape ids), the unmatched centres of each side and the largest
// disagreement of the matched pairwise distances.
void FillAssignment(const SphereCentreSet& a, const SphereCentreSet& b,
                    const Correspondence& best, const Labelling& label,
                    SphereMatchingResult* result) {
  const int na = static_cast<int>(a.centres.size());
  const int nb = static_cast<int>(b.centres.size());
  result->horn = best.horn;
  std::vector<bool> b_used(nb, false);
  int p = 0;
  for (int i = 0; i < na; ++i) {
    const int j = best.a_to_b[i];
    if (j < 0) {
      result->unmatched_a.push_back(i);
      continue;
    }
    b_used[j] = true;
    SphereMatch m;
    m.index_a = i;
    m.index_b = j;
    m.residual = best.horn.residuals[p];
    if (!label.ids.empty()) m.ball_id = label.ids[p];
    result->pairs.push_back(m);
    ++p;
  }
  for (int j = 0; j < nb; ++j)
    if (!b_used[j]) result->unmatched_b.push_back(j);
  for (const SphereMatch& x : result->pairs) {
    for (const SphereMatch& y : result->pairs) {
      const double da = (a.centres[x.index_a] - a.centres[y.index_a]).norm();
      const double db = (b.centres[x.index_b] - b.centres[y.index_b]).norm();
      result->max_distance_disagreement_m =
          std::max(result->max_distance_disagreement_m, std::abs(da - db));
    }
  }
}

// The verdict: ambiguous (not ok) while more than one contender remains;
// else ok, noted when the tape does not label every pair uniquely.
void SetOutcome(const std::vector<Correspondence>& candidates,
                const std::vector<int>& contenders, const Labelling& label,
                const BallTape* tape, SphereMatchingResult* result) {
  const Correspondence& best = candidates[contenders.front()];
  if (contenders.size() > 1) {
    result->ambiguous = true;
    std::ostringstream s;
    s << "ambiguous correspondence: " << contenders.size() << " assignments of "
      << best.num_pairs << " pairs fit equally well (Horn RMS " << best.horn.rms
      << " vs " << candidates[contenders[1]].horn.rms
      << " m); the layout is too symmetric to tell the spheres apart"
      << (tape ? ", even with the tape distances" : "");
    result->message = s.str();
    return;
  }
  result->ok = true;
  if (tape && !label.ids.empty() && !result->labelled) {
    // The correspondence stands; the ids are reported as far as they go.
    result->message =
        "ok (the tape distances do not label every matched sphere uniquely)";
    return;
  }
  result->message = "ok";
}

}  // namespace

bool SphereMatchingOptions::Check(std::string* why) const {
  std::ostringstream s;
  auto nonneg = [](double v) { return v >= 0 && std::isfinite(v); };
  std::string sub;
  if (!nonneg(distance_tolerance_m)) {
    s << "distance_tolerance_m must be finite and >= 0";
  } else if (!nonneg(distance_k_sigma)) {
    s << "distance_k_sigma must be finite and >= 0";
  } else if (max_unmatched < 0) {
    s << "max_unmatched must be >= 0";
  } else if (min_pairs < 3) {
    s << "min_pairs must be >= 3 (Horn needs three pairs)";
  } else if (!nonneg(max_pair_residual_m)) {
    s << "max_pair_residual_m must be finite and >= 0";
  } else if (!(ambiguity_rms_ratio >= 1 &&
               std::isfinite(ambiguity_rms_ratio))) {
    s << "ambiguity_rms_ratio must be finite and >= 1";
  } else if (!nonneg(ambiguity_rms_floor_m)) {
    s << "ambiguity_rms_floor_m must be finite and >= 0";
  } else if (!nonneg(tape_tolerance_m)) {
    s << "tape_tolerance_m must be finite and >= 0";
  } else if (max_search_nodes < 1) {
    s << "max_search_nodes must be >= 1";
  } else if (!horn.Check(&sub)) {
    s << "horn: " << sub;
  }
  if (why) *why = s.str();
  return s.str().empty();
}

// In steps: the input checks, the interpretation tree's candidates, their
// rivals, the tape's verdict on them, then the chosen assignment and the
// outcome.
SphereMatchingResult MatchSpheres(const SphereCentreSet& a,
                                  const SphereCentreSet& b,
                                  const SphereMatchingOptions& options,
                                  const BallTape* tape) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CheckMatchingInput(a, b, tape);
  SphereMatchingResult result;
  result.runner_up_rms_m = kInf;
  const int na = static_cast<int>(a.centres.size());
  const int nb = static_cast<int>(b.centres.size());
  result.message = NonFiniteCentre(a, b);
  if (!result.message.empty()) return result;
  int required = 0;
  result.message = SizeProblem(na, nb, options, &required);
  if (!result.message.empty()) return result;

  CorrespondenceSearch search(a, b, options, required);
  search.Run();
  result.search_nodes = search.nodes();
  if (search.exhausted()) {
    std::ostringstream s;
    s << "the correspondence search gave up after " << options.max_search_nodes
      << " nodes (a very symmetric or very large set); raise "
         "max_search_nodes or remove spheres";
    result.message = s.str();
    return result;
  }
  std::vector<Correspondence>& candidates = search.candidates();
  if (candidates.empty()) {
    result.message = NoCandidateMessage(search, a, b, options, required);
    return result;
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const Correspondence& x, const Correspondence& y) {
              return x.horn.rms < y.horn.rms;
            });
  result.num_equal_size_candidates = search.num_best();
  std::vector<int> contenders = Contenders(candidates, options);
  std::vector<Labelling> labels(candidates.size());
  if (tape && tape->num_balls > 0 && !tape->distances.empty()) {
    const std::vector<int> kept =
        TapeContenders(contenders, candidates, a, b, *tape, options, &labels);
    result.tape_broke_tie = contenders.size() > 1 && kept.size() == 1;
    contenders = kept;
  }

  const int chosen = contenders.front();
  for (size_t k = 0; k < candidates.size(); ++k) {
    if (static_cast<int>(k) == chosen) continue;
    result.runner_up_rms_m =
        std::min(result.runner_up_rms_m, candidates[k].horn.rms);
  }
  const Labelling& label = labels[chosen];
  FillAssignment(a, b, candidates[chosen], label, &result);
  if (tape && !label.ids.empty()) {
    result.tape_rms_m = label.rms_m;
    result.labelled = label.unique && label.num_labelled ==
                                          static_cast<int>(result.pairs.size());
  }
  SetOutcome(candidates, contenders, label, tape, &result);
  return result;
}

}  // namespace mmcal
