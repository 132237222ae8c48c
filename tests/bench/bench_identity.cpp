// bench_identity: face identification per face crop (perception/identity/face_identity.h) with 50
// enrolled people x 5 templates: encode_crop (face cascade, alignment, Tan-Triggs, LBP) and
// identify (the gallery's whitened PCA), beside encode_crop with align_by_eyes (the eye cascades
// too: what every crop cost before they were skipped), against a baseline in the same run, OpenCV's
// LBPHFaceRecognizer (radius 1, 8 neighbours, 8 x 8 grid) trained on the same 250 crops, predicting
// the same probes. Crops are ORL faces
// (../shared/data/orl-faces; people beyond its 39 reuse its images under new names); without the
// data it skips loudly.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/face.hpp>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "perception/identity/face_identity.h"
#include "tests/bench/bench_stats.h"

using namespace hri;

int main() {
  const std::string orl = HRI_SOURCE_DIR "/../shared/data/orl-faces";
  namespace fs = std::filesystem;
  if (!fs::is_directory(orl)) {
    std::printf("bench_identity: skipped, %s is absent\n", orl.c_str());
    return 0;
  }
  std::vector<std::vector<cv::Mat>> people;
  for (const auto& d : fs::directory_iterator(orl)) {
    if (!d.is_directory()) continue;
    std::vector<cv::Mat> imgs;
    for (const auto& f : fs::directory_iterator(d.path()))
      if (auto m = cv::imread(f.path().string(), cv::IMREAD_GRAYSCALE); !m.empty())
        imgs.push_back(m);
    if (imgs.size() >= 6) people.push_back(imgs);
  }
  auto created = FaceIdentifier::create();
  if (!created.ok() || people.empty()) return 1;
  FaceIdentifier& id = **created;
  IdentityOptions by_eyes;
  by_eyes.align_by_eyes = true;
  auto created_eyes = FaceIdentifier::create(by_eyes);
  if (!created_eyes.ok()) return 1;
  constexpr int kPeople = 50, kTemplates = 5;
  std::vector<GalleryEntry> gallery;
  std::vector<cv::Mat> lbph_images;
  std::vector<int> lbph_labels;
  for (int p = 0; p < kPeople; ++p) {
    const auto& imgs = people[p % people.size()];
    GalleryEntry g{"user" + std::to_string(p), 0, {}};
    for (int i = 0; i < kTemplates; ++i) {
      g.templates.push_back(id.encode_crop(imgs[i]).value().face);
      lbph_images.push_back(imgs[i]);
      lbph_labels.push_back(p);
    }
    gallery.push_back(std::move(g));
  }
  using clock = std::chrono::steady_clock;
  auto ms = [](clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); };
  // Learning the gallery's space (set_gallery, run whenever enrolment changes), against the space
  // without mirrored views and within-person whitening as the same-run baseline.
  IdentityOptions plain_space;
  plain_space.mirror_gallery = false;
  plain_space.within_person_whitening = 0;
  auto created_plain = FaceIdentifier::create(plain_space);
  if (!created_plain.ok()) return 1;
  std::vector<double> learn, learn_plain;
  for (int rep = 0; rep < 3; ++rep) {
    const auto t0 = clock::now();
    id.set_gallery(gallery);
    const auto t1 = clock::now();
    (*created_plain)->set_gallery(gallery);
    const auto t2 = clock::now();
    learn.push_back(ms(t1 - t0));
    learn_plain.push_back(ms(t2 - t1));
  }
  auto lbph = cv::face::LBPHFaceRecognizer::create(1, 8, 8, 8);
  lbph->train(lbph_images, lbph_labels);
  std::vector<cv::Mat> probes;
  for (const auto& imgs : people)
    for (size_t i = kTemplates; i < imgs.size(); ++i) probes.push_back(imgs[i]);

  std::vector<double> encode, identify, total, base, eyes, identify_plain;
  int sink = 0;
  for (int rep = 0; rep < 3; ++rep) {
    for (const auto& m : probes) {
      const auto t0 = clock::now();
      auto e = id.encode_crop(m);
      const auto t1 = clock::now();
      const auto d = id.identify({e.value().face}, 0);
      const auto t2 = clock::now();
      int label = -1;
      double conf = 0;
      lbph->predict(m, label, conf);
      const auto t3 = clock::now();
      sink += static_cast<int>((*created_eyes)->encode_crop(m).value().face.values.size());
      const auto t4 = clock::now();
      sink += static_cast<int>((*created_plain)->identify({e.value().face}, 0).candidates.size());
      const auto t5 = clock::now();
      identify_plain.push_back(ms(t5 - t4));
      sink += static_cast<int>(d.candidates.size()) + label;
      eyes.push_back(ms(t4 - t3));
      encode.push_back(ms(t1 - t0));
      identify.push_back(ms(t2 - t1));
      total.push_back(ms(t2 - t0));
      base.push_back(ms(t3 - t2));
    }
  }
  const double me = bench::median(encode), mi = bench::median(identify), mt = bench::median(total),
               mb = bench::median(base), mey = bench::median(eyes);
  std::printf("%zu probes x 3, %d people x %d templates (%zu in the gallery)\n", probes.size(),
              kPeople, kTemplates, id.gallery_size());
  std::printf("  %-34s %8.3f ms\n", "encode_crop (median)", me);
  std::printf("  %-34s %8.3f ms\n", "encode_crop, align_by_eyes (median)", mey);
  std::printf("  %-34s %8.3f ms (%s)\n", "identify (median)", mi,
              id.gallery_learned() ? "whitened PCA" : "Hellinger");
  std::printf("  %-34s %8.3f ms\n", "  without mirrors and WCCN", bench::median(identify_plain));
  std::printf("  %-34s %8.3f ms\n", "encode + identify (median)", mt);
  std::printf("  %-34s %8.1f ms\n", "set_gallery, learning (median)", bench::median(learn));
  std::printf("  %-34s %8.1f ms\n", "  without mirrors and WCCN", bench::median(learn_plain));
  std::printf("  %-34s %8.3f ms\n", "baseline: OpenCV LBPH predict", mb);
  std::printf(
      "bench_identity: people=%d encode_ms=%.3f identify_ms=%.3f per_crop_ms=%.3f "
      "encode_by_eyes_ms=%.3f lbph_ms=%.3f ratio=%.2f learn_ms=%.1f learn_plain_ms=%.1f "
      "(sink %d)\n",
      kPeople, me, mi, mt, mey, mb, mt / mb, bench::median(learn), bench::median(learn_plain),
      sink % 7);
  return 0;
}
