#include "perception/identity/identity_eval.h"

#include <algorithm>
#include <climits>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <map>
#include <random>
#include <sstream>

#include "perception/identity/face_identity.h"
#include "perception/identity/identity_sim.h"
#include "perception/vision/image_io.h"

namespace hri {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

struct Person {
  std::string id;
  std::vector<std::string> images;  // file names, in numeric order
  std::vector<FaceTemplate> faces;  // encoded, same order
};

// Folders of images, the folder name being the person; encoded once.
Result<std::vector<Person>> load_people(const std::string& dir, const FaceIdentifier& id) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return Status::NotFound("no such folder: " + dir);
  std::vector<Person> people;
  for (const auto& d : fs::directory_iterator(dir, ec)) {
    if (!d.is_directory()) continue;
    Person p;
    p.id = d.path().filename().string();
    std::vector<std::pair<long, std::string>> files;
    for (const auto& f : fs::directory_iterator(d.path(), ec)) {
      if (!f.is_regular_file()) continue;
      const std::string stem = f.path().stem().string();
      char* end = nullptr;
      const long n = std::strtol(stem.c_str(), &end, 10);
      files.emplace_back(end && *end == '\0' ? n : 1L << 30, f.path().filename().string());
    }
    std::sort(files.begin(), files.end());
    for (const auto& [n, name] : files) {
      const cv::Mat img = vision::read_image((d.path() / name).string(), vision::ImageMode::kGrey);
      if (img.empty()) continue;  // README.orig and the like
      auto e = id.encode_crop(img);
      if (!e.ok()) continue;
      p.images.push_back(name);
      p.faces.push_back(std::move(e->face));
    }
    if (!p.faces.empty()) people.push_back(std::move(p));
  }
  if (people.empty()) return Status::NotFound("no person folders with images in " + dir);
  std::sort(people.begin(), people.end(), [](const Person& a, const Person& b) {
    return a.id.size() != b.id.size() ? a.id.size() < b.id.size() : a.id < b.id;
  });
  return people;
}

struct Probe {
  std::string truth;     // the person; empty: a stranger
  IdentityDecision raw;  // with accept_distance 1 and margin 0: only the candidates matter
};

struct Tally {
  int enrolled = 0, closed_ok = 0, open_ok = 0, rejected = 0, ambiguous = 0;
  int strangers = 0, false_accepts = 0, stranger_ambiguous = 0;
  Tally& operator+=(const Tally& r) {
    enrolled += r.enrolled;
    closed_ok += r.closed_ok;
    open_ok += r.open_ok;
    rejected += r.rejected;
    ambiguous += r.ambiguous;
    strangers += r.strangers;
    false_accepts += r.false_accepts;
    stranger_ambiguous += r.stranger_ambiguous;
    return *this;
  }
  double rank1() const { return enrolled ? double(open_ok) / enrolled : 0; }
  double closed() const { return enrolled ? double(closed_ok) / enrolled : 0; }
  double fa() const { return strangers ? double(false_accepts) / strangers : 0; }
  json to_json() const {
    return {{"enrolled_probes", enrolled},
            {"closed_rank1", closed()},
            {"rank1", rank1()},
            {"rejected", rejected},
            {"ambiguous", ambiguous},
            {"stranger_probes", strangers},
            {"false_accepts", false_accepts},
            {"false_accept", fa()},
            {"stranger_ambiguous", stranger_ambiguous}};
  }
};

// The decision identify() makes with thresholds (accept, margin) on heightless probes, from the
// candidates of a run with no rejection (the same rule as FaceIdentifier::identify).
Tally score(const std::vector<Probe>& probes, double accept, double margin) {
  Tally t;
  for (const auto& p : probes) {
    const auto& c = p.raw.candidates;
    const bool known = !p.truth.empty();
    if (known) {
      ++t.enrolled;
      t.closed_ok += !c.empty() && c[0].user_id == p.truth;
    } else {
      ++t.strangers;
    }
    if (c.empty() || c[0].distance > accept) {
      t.rejected += known;
      continue;
    }
    if (c.size() > 1 && c[1].distance - c[0].distance < margin) {
      (known ? t.ambiguous : t.stranger_ambiguous) += 1;
      continue;
    }
    if (known)
      t.open_ok += c[0].user_id == p.truth;
    else
      ++t.false_accepts;
  }
  return t;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string row(const std::string& name, const Tally& t) {
  char b[256];
  std::snprintf(b, sizeof b, "  %-22s %6.3f %6.3f %5d %5d %5d | %5.3f %5d %5d\n", name.c_str(),
                t.closed(), t.rank1(), t.enrolled, t.rejected, t.ambiguous, t.fa(), t.strangers,
                t.stranger_ambiguous);
  return b;
}
constexpr const char* kHeader = "  %-22s closed   rank1 probes unkn  ambig | FA    strgr ambig\n";

// The highest fit-half rank-1 with false accepts <= 5% over a grid of the two thresholds.
std::pair<double, double> fit_thresholds(const std::vector<Probe>& fit) {
  std::vector<double> accepts;
  for (const auto& p : fit)
    if (!p.raw.candidates.empty()) accepts.push_back(p.raw.candidates[0].distance);
  std::sort(accepts.begin(), accepts.end());
  double best_accept = 0, best_margin = 0, best = -1;
  for (double margin : {0.0, 0.0025, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05}) {
    for (double a : accepts) {
      const Tally t = score(fit, a, margin);
      if (t.fa() > 0.05) continue;
      // Ties: the smaller margin, then the lower accept distance (the stricter threshold).
      if (t.rank1() > best + 1e-12) {
        best = t.rank1();
        best_accept = a;
        best_margin = margin;
      }
    }
  }
  return {best_accept, best_margin};
}

// Identifies q against the gallery already set.
std::vector<Probe> identify_all(const FaceIdentifier& id,
                                const std::vector<std::pair<std::string, const FaceTemplate*>>& q) {
  std::vector<Probe> out;
  out.reserve(q.size());
  for (const auto& [truth, face] : q) out.push_back({truth, id.identify({*face}, 0)});
  return out;
}

std::vector<Probe> run_probes(FaceIdentifier& id, const std::vector<GalleryEntry>& gallery,
                              const std::vector<std::pair<std::string, const FaceTemplate*>>& q) {
  id.set_gallery(gallery);
  return identify_all(id, q);
}

}  // namespace

// Without --data: the simulated protocol (identity_sim.h), two people of different heights with
// alike faces, the height cue deciding, and pairs of the same height left ambiguous.
Result<EvalOutcome> eval_identity_simulated(const EvalArgs& args) {
  auto r = eval_identity_sim({}, args.seed);
  if (!r.ok()) return r.status();
  std::ostringstream rep;
  rep << "Simulated scenes (seed " << args.seed
      << "): two people with the same rendered face, enrolled by learning-mode capture with\n"
         "identical galleries (twins), identified in fresh runs; only the measured height tells "
         "them apart.\n\n| heights (m) | skin | probe | measured height (m) | outcome |\n"
         "|---|---|---|---|---|\n";
  for (const auto& row : r->rows) {
    char h[64];
    std::snprintf(h, sizeof h, "%.2f / %.2f", row["heights"][0].get<double>(),
                  row["heights"][1].get<double>());
    char m[32];
    std::snprintf(m, sizeof m, "%.3f", row["measured_height_m"].get<double>());
    rep << "| " << h << " | " << row["skin"].get<std::string>() << " | "
        << row["probe"].get<std::string>() << " | " << m << " | "
        << row["outcome"].get<std::string>() << " |\n";
  }
  EvalOutcome out;
  out.report = rep.str();
  out.metrics = {
      {"height_decided",
       std::to_string(r->height_decided) + "/" + std::to_string(r->expected_height)},
      {"ambiguous", std::to_string(r->ambiguous) + "/" + std::to_string(r->expected_ambiguous)},
      {"wrong", std::to_string(r->wrong)},
      {"probes", std::to_string(r->probes)}};
  out.details = {{"rows", r->rows}};
  return out;
}

Result<EvalOutcome> eval_identity(const EvalArgs& args) {
  if (!args.data) return eval_identity_simulated(args);
  // The raw run: no rejection and no margin, so each probe's candidates decide every threshold.
  IdentityOptions raw_options;
  raw_options.accept_distance = 1.0;
  raw_options.ambiguity_margin = 0.0;
  raw_options.plain_accept_distance = 1.0;
  raw_options.plain_ambiguity_margin = 0.0;
  auto created = FaceIdentifier::create(raw_options);
  if (!created.ok()) return created.status();
  FaceIdentifier& id = **created;
  // The same recogniser without the learned projection (Hellinger distances), for comparison.
  IdentityOptions plain_options = raw_options;
  plain_options.learn_min_templates = INT_MAX;
  auto created_plain = FaceIdentifier::create(plain_options);
  if (!created_plain.ok()) return created_plain.status();
  FaceIdentifier& plain = **created_plain;
  const IdentityOptions defaults;
  // The default thresholds of the space the identifier's gallery is in.
  auto default_thresholds = [&](const FaceIdentifier& f) {
    return f.gallery_learned()
               ? std::make_pair(defaults.accept_distance, defaults.ambiguity_margin)
               : std::make_pair(defaults.plain_accept_distance, defaults.plain_ambiguity_margin);
  };

  auto data = load_people(*args.data, id);
  if (!data.ok()) return data.status();
  std::ostringstream rep;
  EvalOutcome out;
  int images = 0;
  for (const auto& p : *data) images += static_cast<int>(p.faces.size());

  if (args.train) {
    auto train = load_people(*args.train, id);
    if (!train.ok()) return train.status();
    std::vector<GalleryEntry> gallery;
    for (const auto& p : *train) gallery.push_back({p.id, 0, p.faces});
    std::vector<std::pair<std::string, const FaceTemplate*>> q;
    for (const auto& p : *data) {
      const bool enrolled =
          std::any_of(train->begin(), train->end(), [&](const Person& t) { return t.id == p.id; });
      for (const auto& f : p.faces) q.emplace_back(enrolled ? p.id : "", &f);
    }
    const auto probes = run_probes(id, gallery, q);
    const auto [accept, margin] = default_thresholds(id);
    const Tally t = score(probes, accept, margin);
    rep << "identity: " << train->size() << " people enrolled from " << *args.train << ", "
        << images << " images of " << data->size() << " people identified from " << *args.data
        << "\n"
        << "thresholds: the IdentityOptions defaults for "
        << (id.gallery_learned() ? "the learned space" : "Hellinger distances") << " (" << accept
        << ", ambiguity margin " << margin << ")\n";
    char h[256];
    std::snprintf(h, sizeof h, kHeader, "");
    rep << h << row("defaults", t);
    out.report = rep.str();
    out.metrics = {{"rank1", fmt("%.3f", t.rank1())},
                   {"false_accept", fmt("%.3f", t.fa())},
                   {"closed_rank1", fmt("%.3f", t.closed())}};
    out.details = {{"mode", "train"}, {"defaults", t.to_json()}};
    return out;
  }

  // Seeded splits of the people (see the header): the first is printed in full, all of them are
  // summed into the summary and the last line.
  constexpr int kSplits = 10;
  constexpr int kKs[] = {1, 3, 5};
  constexpr int kNk = static_cast<int>(std::size(kKs));
  constexpr int kK5 = kNk - 1;  // the goal's k = 5
  struct SplitResult {
    Tally fit[kNk], report[kNk], defaults[kNk];
    double accept[kNk] = {}, margin[kNk] = {};
  };
  std::vector<SplitResult> splits;
  rep << "identity: " << images << " images of " << data->size() << " people in " << *args.data
      << " (aligned by " << (defaults.align_by_eyes ? "the eyes when found" : "the face box")
      << (defaults.mirror_gallery ? ", enrolled templates also matched mirrored" : "")
      << "; distances in the gallery's whitened PCA"
      << (defaults.within_person_whitening > 0 ? " with within-person whitening" : "") << " with "
      << defaults.learn_min_people << "+ people, " << defaults.learn_min_templates
      << "+ templates and 2+ per person on average, else Hellinger)\n";
  out.details = {{"mode", "split"}, {"seed", args.seed}, {"k", json::object()}};
  for (int split = 0; split < kSplits; ++split) {
    const std::uint64_t seed = args.seed + split;
    const bool verbose = split == 0;
    std::vector<size_t> order(data->size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::mt19937_64 rng(seed);
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<int> half(data->size()), stranger(data->size());
    const size_t cut = order.size() / 2;
    for (size_t r = 0; r < order.size(); ++r) {
      half[order[r]] = r < cut ? 0 : 1;
      const size_t in_half = r < cut ? r : r - cut;
      stranger[order[r]] = in_half % 4 == 3;
    }
    // Each person's image order for enrolment (the first k of a seeded permutation).
    std::vector<std::vector<size_t>> perm(data->size());
    for (size_t i = 0; i < data->size(); ++i) {
      perm[i].resize((*data)[i].faces.size());
      for (size_t j = 0; j < perm[i].size(); ++j) perm[i][j] = j;
      std::shuffle(perm[i].begin(), perm[i].end(), rng);
    }
    if (verbose) {
      int fit_people = 0, fit_strangers = 0, report_people = 0, report_strangers = 0;
      for (size_t i = 0; i < data->size(); ++i) {
        (half[i] == 0 ? fit_people : report_people) += 1;
        (half[i] == 0 ? fit_strangers : report_strangers) += stranger[i];
      }
      rep << "split (seed " << seed << "): fit half " << fit_people << " people (" << fit_strangers
          << " strangers), report half " << report_people << " people (" << report_strangers
          << " strangers); strangers are never enrolled\n"
          << "thresholds fitted on the fit half (best rank-1 with false accepts <= 5%), figures "
             "below are the report half's\n"
          << "columns: closed-set rank-1, open-set rank-1, enrolled probes, rejected as unknown, "
             "ambiguous | strangers: false-accept rate, probes, ambiguous\n";
    }
    SplitResult result;
    for (int ki = 0; ki < kNk; ++ki) {
      const int k = kKs[ki];
      std::vector<GalleryEntry> gallery;
      std::vector<std::pair<std::string, const FaceTemplate*>> fit_q, report_q;
      for (size_t i = 0; i < data->size(); ++i) {
        const Person& p = (*data)[i];
        const bool enrol = !stranger[i] && static_cast<int>(p.faces.size()) > k;
        if (enrol) {
          GalleryEntry g{p.id, 0, {}};
          for (int j = 0; j < k; ++j) g.templates.push_back(p.faces[perm[i][j]]);
          gallery.push_back(std::move(g));
        }
        auto& q = half[i] == 0 ? fit_q : report_q;
        for (size_t j = enrol ? k : 0; j < p.faces.size(); ++j)
          q.emplace_back(enrol ? p.id : "", &p.faces[perm[i][j]]);
      }
      id.set_gallery(gallery);
      const auto fit = identify_all(id, fit_q);
      const auto report = identify_all(id, report_q);
      const auto [accept, margin] = fit_thresholds(fit);
      result.fit[ki] = score(fit, accept, margin);
      result.accept[ki] = accept;
      result.margin[ki] = margin;
      result.report[ki] = score(report, accept, margin);
      const auto [default_accept, default_margin] = default_thresholds(id);
      result.defaults[ki] = score(report, default_accept, default_margin);
      if (!verbose) continue;
      const Tally& fitted_fit = result.fit[ki];
      const Tally& fitted = result.report[ki];
      const Tally& with_defaults = result.defaults[ki];
      // The Hellinger distances alone (no learned projection), thresholds fitted the same way.
      const auto plain_fit = run_probes(plain, gallery, fit_q);
      const auto [plain_accept, plain_margin] = fit_thresholds(plain_fit);
      const Tally plain_report = score(identify_all(plain, report_q), plain_accept, plain_margin);
      char h[256];
      std::snprintf(h, sizeof h, kHeader, ("k = " + std::to_string(k)).c_str());
      rep << "\n" << h;
      rep << row("fit half, fitted", fitted_fit) << row("report half, fitted", fitted)
          << row("report half, defaults", with_defaults)
          << row("report, Hellinger only", plain_report);
      rep << "  fitted: accept_distance " << fmt("%.4f", accept) << ", ambiguity_margin "
          << fmt("%.4f", margin) << " (" << (id.gallery_learned() ? "learned space" : "Hellinger")
          << "; defaults " << default_accept << ", " << default_margin << "); Hellinger only "
          << fmt("%.4f", plain_accept) << ", " << fmt("%.4f", plain_margin) << "\n";
      out.details["k"][std::to_string(k)] = {{"learned", id.gallery_learned()},
                                             {"accept_distance", accept},
                                             {"ambiguity_margin", margin},
                                             {"fit", fitted_fit.to_json()},
                                             {"report", fitted.to_json()},
                                             {"report_defaults", with_defaults.to_json()},
                                             {"report_hellinger", plain_report.to_json()}};
    }
    splits.push_back(result);
  }
  // Over the splits: the report halves' probes pooled (every split's report half has the same
  // people count, so this is also the mean), and the spread of the split figures.
  rep << "\nover " << kSplits << " splits (seeds " << args.seed << ".." << args.seed + kSplits - 1
      << "), each with its own fitted thresholds: report halves pooled, [lowest, highest] split\n";
  char h[256];
  std::snprintf(h, sizeof h, kHeader, "");
  rep << h;
  out.details["splits"] = json::array();
  Tally pooled[kNk], pooled_defaults[kNk], pooled_fit[kNk];
  for (int ki = 0; ki < kNk; ++ki) {
    Tally& t = pooled[ki];
    double lo_rank1 = 1, hi_rank1 = 0, lo_fa = 1, hi_fa = 0;
    for (const auto& s : splits) {
      const Tally& r = s.report[ki];
      t += r;
      pooled_defaults[ki] += s.defaults[ki];
      pooled_fit[ki] += s.fit[ki];
      lo_rank1 = std::min(lo_rank1, r.rank1());
      hi_rank1 = std::max(hi_rank1, r.rank1());
      lo_fa = std::min(lo_fa, r.fa());
      hi_fa = std::max(hi_fa, r.fa());
    }
    rep << row("k = " + std::to_string(kKs[ki]) + " report, pooled", t) << "  "
        << std::string(22, ' ') << "        [" << fmt("%.3f", lo_rank1) << ", "
        << fmt("%.3f", hi_rank1) << "]" << std::string(19, ' ') << "[" << fmt("%.3f", lo_fa) << ", "
        << fmt("%.3f", hi_fa) << "]\n";
    rep << row("  the same, defaults", pooled_defaults[ki])
        << row("  fit halves (fitting)", pooled_fit[ki]);
    out.details["pooled"][std::to_string(kKs[ki])] = t.to_json();
    out.details["pooled_defaults"][std::to_string(kKs[ki])] = pooled_defaults[ki].to_json();
    out.details["pooled_fit"][std::to_string(kKs[ki])] = pooled_fit[ki].to_json();
  }
  for (size_t i = 0; i < splits.size(); ++i)
    out.details["splits"].push_back({{"seed", args.seed + i},
                                     {"k5_accept_distance", splits[i].accept[kK5]},
                                     {"k5_ambiguity_margin", splits[i].margin[kK5]},
                                     {"k5_fit", splits[i].fit[kK5].to_json()},
                                     {"k5_report", splits[i].report[kK5].to_json()}});
  for (int ki = 0; ki < kNk; ++ki) {
    const std::string k = std::to_string(kKs[ki]);
    out.metrics.push_back({"rank1_k" + k, fmt("%.3f", pooled[ki].rank1())});
    out.metrics.push_back({"false_accept_k" + k, fmt("%.3f", pooled[ki].fa())});
  }
  const Tally& k5 = pooled[kK5];
  // The baseline protocol (OpenCV's LBPH 0.949, Eigenfaces 0.957, Fisherfaces 0.897):
  // the first 5 images of every person with 8 enrolled, the other 3 identified, closed set.
  {
    std::vector<GalleryEntry> gallery;
    std::vector<std::pair<std::string, const FaceTemplate*>> q;
    for (const auto& p : *data) {
      if (p.faces.size() != 8) continue;
      gallery.push_back({p.id, 0, {p.faces.begin(), p.faces.begin() + 5}});
      for (size_t j = 5; j < p.faces.size(); ++j) q.emplace_back(p.id, &p.faces[j]);
    }
    const Tally learned = score(run_probes(id, gallery, q), 1.0, 0.0);
    const Tally hellinger = score(run_probes(plain, gallery, q), 1.0, 0.0);
    rep << "\nthe issue's baseline protocol: the first 5 images of each of " << gallery.size()
        << " people enrolled, the other 3 identified (" << learned.enrolled
        << " probes), closed-set rank-1\n"
        << "  this recogniser " << fmt("%.3f", learned.closed()) << " (Hellinger only "
        << fmt("%.3f", hellinger.closed())
        << "); OpenCV as measured in issue 8: LBPH 0.949, Eigenfaces 0.957, Fisherfaces 0.897\n";
    out.details["baseline_protocol"] = {{"people", gallery.size()},
                                        {"probes", learned.enrolled},
                                        {"closed_rank1", learned.closed()},
                                        {"closed_rank1_hellinger", hellinger.closed()}};
    out.metrics.push_back({"baseline_protocol_rank1", fmt("%.3f", learned.closed())});
  }
  out.report = rep.str();
  out.metrics.insert(out.metrics.begin(), {{"rank1", fmt("%.3f", k5.rank1())},
                                           {"false_accept", fmt("%.3f", k5.fa())},
                                           {"closed_rank1", fmt("%.3f", k5.closed())}});
  return out;
}

}  // namespace hri
