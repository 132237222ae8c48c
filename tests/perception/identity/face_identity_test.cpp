// FaceIdentifier (perception/identity/face_identity.h): templates, bad input, identification on
// real ORL faces (skipped loudly without ../shared/data), the height cue, gallery replacement.
#include "perception/identity/face_identity.h"

#include <atomic>
#include <catch2/catch.hpp>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <thread>

namespace {

using namespace hri;

const std::string kOrl = HRI_SOURCE_DIR "/../shared/data/orl-faces";

// The data tests skip loudly without ORL.
bool have_orl() {
  if (std::filesystem::is_directory(kOrl)) return true;
  WARN("skipped: " << kOrl << " is absent (../shared/data not installed)");
  return false;
}

std::unique_ptr<FaceIdentifier> make(const IdentityOptions& o = {}) {
  auto r = FaceIdentifier::create(o);
  REQUIRE(r.ok());
  return std::move(r).value();
}

FaceTemplate encode_file(const FaceIdentifier& id, const std::string& path) {
  const cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  REQUIRE(!img.empty());
  auto e = id.encode_crop(img);
  REQUIRE(e.ok());
  return e->face;
}

// A face-like synthetic crop (no data needed): an ellipse with two dark eyes and a mouth.
cv::Mat synthetic_face(int variant) {
  cv::Mat m(112, 92, CV_8U, cv::Scalar(40));
  cv::ellipse(m, {46, 56}, {34, 46}, 0, 0, 360, cv::Scalar(170 + variant * 5), -1);
  cv::circle(m, {32 + variant, 46}, 5, cv::Scalar(30), -1);
  cv::circle(m, {60 - variant, 46}, 5, cv::Scalar(30), -1);
  cv::ellipse(m, {46, 80}, {14, 5}, 0, 0, 180, cv::Scalar(60), 2);
  return m;
}

TEST_CASE("Face templates round-trip through their text and refuse other versions", "[identity]") {
  auto id = make();
  auto e = id->encode_crop(synthetic_face(0));
  REQUIRE(e.ok());
  const std::string text = encode_template(e->face);
  CHECK(text.size() <= 16 * 1024);
  auto back = decode_template(text);
  REQUIRE(back.ok());
  CHECK(back->version == 1);
  CHECK(back->values == e->face.values);

  FaceTemplate v2 = e->face;
  v2.version = 2;
  auto refused = decode_template(encode_template(v2));
  REQUIRE(!refused.ok());
  CHECK(refused.status().code() == Status::Code::kInvalidArgument);
  CHECK(refused.status().message().find("version 2") != std::string::npos);

  CHECK(decode_template("hello").status().code() == Status::Code::kInvalidArgument);
  CHECK(decode_template("hri-face-v1:!!!!").status().code() == Status::Code::kInvalidArgument);
  CHECK(decode_template("hri-face-v1:AAAA").status().message().find("values") != std::string::npos);
}

TEST_CASE("Bytes that are not an image and images without a face are refused clearly",
          "[identity]") {
  auto id = make();
  auto not_image = id->encode_image("this is not an image");
  REQUIRE(!not_image.ok());
  CHECK(not_image.status().code() == Status::Code::kInvalidArgument);
  CHECK(not_image.status().message() == "not an image (PNG, JPEG or binary PNM)");

  std::vector<unsigned char> png;
  REQUIRE(cv::imencode(".png", cv::Mat(240, 320, CV_8UC3, cv::Scalar(128, 128, 128)), png));
  auto grey =
      id->encode_image(std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
  REQUIRE(!grey.ok());
  CHECK(grey.status().code() == Status::Code::kNotFound);
  CHECK(grey.status().message() == "no face in the image");

  CHECK(id->encode_crop(cv::Mat()).status().code() == Status::Code::kInvalidArgument);
  CHECK(id->encode_crop(cv::Mat(10, 10, CV_8U, cv::Scalar(0))).status().code() ==
        Status::Code::kInvalidArgument);
}

TEST_CASE("Identical faces of two people are told apart by height, or stay ambiguous",
          "[identity]") {
  auto id = make();
  auto e = id->encode_crop(synthetic_face(0));
  REQUIRE(e.ok());
  const FaceTemplate t = e->face;
  id->set_gallery({{"anna", 1.62, {t}}, {"bea", 1.80, {t}}});
  CHECK(id->gallery_size() == 2);

  const auto by_height = id->identify({t}, 1.79);
  CHECK(by_height.how == IdentifiedBy::kFaceAndHeight);
  CHECK(by_height.user_id == "bea");
  CHECK(to_string(by_height.how) == "face+height");
  CHECK(by_height.candidates.size() == 2);

  CHECK(id->identify({t}, 1.63).user_id == "anna");
  // Neither height within 6 cm, or no height measured: ambiguous, nobody named.
  const auto neither = id->identify({t}, 1.71);
  CHECK(neither.how == IdentifiedBy::kAmbiguous);
  CHECK(neither.user_id.empty());
  CHECK(id->identify({t}, 0).how == IdentifiedBy::kAmbiguous);

  id->set_gallery({{"anna", 1.70, {t}}, {"bea", 1.70, {t}}});
  const auto same = id->identify({t}, 1.70);
  CHECK(same.how == IdentifiedBy::kAmbiguous);
  CHECK(to_string(same.how) == "ambiguous");
}

TEST_CASE("set_gallery replaces the previous gallery", "[identity]") {
  auto id = make();
  const FaceTemplate a = id->encode_crop(synthetic_face(0))->face;
  const FaceTemplate b = id->encode_crop(synthetic_face(3))->face;
  id->set_gallery({{"anna", 0, {a, a}}, {"bea", 0, {b}}});
  CHECK(id->gallery_size() == 3);
  id->set_gallery({{"carl", 0, {b}}});
  CHECK(id->gallery_size() == 1);
  const auto d = id->identify({a}, 0);
  REQUIRE(!d.candidates.empty());
  CHECK(d.candidates.size() == 1);
  CHECK(d.candidates[0].user_id == "carl");
  id->set_gallery({});
  CHECK(id->identify({a}, 0).how == IdentifiedBy::kUnknown);
  CHECK(id->identify({a}, 0).candidates.empty());
}

TEST_CASE("A gallery with several templates per person learns its space; one each stays Hellinger",
          "[identity]") {
  auto id = make();
  // 26 synthetic people (brightness, eye spacing, a mark), three shifted shots each.
  std::vector<GalleryEntry> gallery;
  std::vector<GalleryEntry> singles;
  cv::RNG rng(7);
  auto shot = [&](int person) {
    cv::Mat m = synthetic_face(person % 6);
    cv::circle(m, {46, 26 + 4 * (person / 6)}, 6, cv::Scalar(90), -1);
    // Each shot a little shifted and brighter or darker.
    const cv::Mat shift =
        (cv::Mat_<double>(2, 3) << 1, 0, rng.uniform(-1.5, 1.5), 0, 1, rng.uniform(-1.5, 1.5));
    cv::Mat out;
    cv::warpAffine(m, out, shift, m.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    out.convertTo(out, CV_8U, rng.uniform(0.85, 1.15));
    return out;
  };
  for (int p = 0; p < 26; ++p) {
    GalleryEntry g{"p" + std::to_string(p), 0, {}};
    for (int s = 0; s < 3; ++s) g.templates.push_back(id->encode_crop(shot(p))->face);
    singles.push_back({g.user_id, 0, {g.templates[0]}});
    gallery.push_back(std::move(g));
  }
  id->set_gallery(singles);
  CHECK(!id->gallery_learned());
  id->set_gallery(gallery);
  CHECK(id->gallery_learned());
  CHECK(id->gallery_size() == 78);
  for (int p = 0; p < 26; p += 5) {
    const auto d = id->identify({id->encode_crop(shot(p))->face}, 0);
    REQUIRE(d.candidates.size() == 5);
    for (size_t i = 0; i + 1 < d.candidates.size(); ++i)
      CHECK(d.candidates[i].distance <= d.candidates[i + 1].distance);
    CHECK(d.candidates[0].distance >= 0);
    CHECK(d.candidates[4].distance <= 1);
  }
  // Too few templates: Hellinger again.
  gallery.resize(20);
  id->set_gallery(gallery);
  CHECK(!id->gallery_learned());
}

TEST_CASE("On ORL faces an enrolled person is found and a stranger comes out unknown",
          "[identity][data]") {
  if (!have_orl()) return;
  auto id = make();
  // Enrol five images each of s3, s4, s6, s9, s12 (shared images); s20 is the stranger.
  std::vector<GalleryEntry> gallery;
  const std::vector<std::pair<std::string, std::vector<int>>> people = {{"s3", {1, 2, 3, 4, 7}},
                                                                        {"s4", {1, 2, 3, 5, 6}},
                                                                        {"s6", {1, 2, 4, 6, 7}},
                                                                        {"s9", {1, 2, 3, 4, 5}},
                                                                        {"s12", {1, 2, 5, 6, 7}}};
  for (const auto& [who, images] : people) {
    GalleryEntry g{who, 0, {}};
    for (int i : images)
      g.templates.push_back(encode_file(*id, kOrl + "/" + who + "/" + std::to_string(i) + ".pgm"));
    gallery.push_back(std::move(g));
  }
  id->set_gallery(gallery);
  CHECK(id->gallery_size() == 25);  // the mirrored views are not counted
  CHECK(!id->gallery_learned());    // five people: Hellinger distances
  int found = 0;
  for (const auto& [who, path] :
       std::vector<std::pair<std::string, std::string>>{{"s3", "/s3/8.pgm"},
                                                        {"s4", "/s4/8.pgm"},
                                                        {"s6", "/s6/9.pgm"},
                                                        {"s9", "/s9/8.pgm"},
                                                        {"s12", "/s12/9.pgm"}}) {
    const auto d = id->identify({encode_file(*id, kOrl + path)}, 0);
    REQUIRE(!d.candidates.empty());
    found += d.how == IdentifiedBy::kFace && d.user_id == who;
  }
  CHECK(found >= 4);
  int named = 0;
  for (int i : {1, 3, 4, 6}) {
    const auto d = id->identify({encode_file(*id, kOrl + "/s20/" + std::to_string(i) + ".pgm")}, 0);
    named += !d.user_id.empty();
  }
  CHECK(named == 0);
  // Uploaded bytes of a tight ORL crop count as a face.
  std::vector<unsigned char> png;
  REQUIRE(cv::imencode(".png", cv::imread(kOrl + "/s3/8.pgm", cv::IMREAD_GRAYSCALE), png));
  auto up =
      id->encode_image(std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
  CHECK(up.ok());
}

TEST_CASE("A template's mirror is the template of the mirrored face", "[identity][data]") {
  if (!have_orl()) return;
  auto id = make();
  // Hellinger distance between templates, as identify uses for small galleries.
  auto distance = [&](const FaceTemplate& a, const FaceTemplate& b) {
    IdentityOptions o;
    o.mirror_gallery = false;
    auto one = make(o);
    one->set_gallery({{"a", 0, {a}}});
    return one->identify({b}, 0).candidates.at(0).distance;
  };
  int closer = 0, cases = 0;
  double ratio_sum = 0;
  for (const std::string who : {"s3", "s9", "s20", "s31"}) {
    for (int i : {1, 3, 7}) {  // images each of these four has
      const cv::Mat img =
          cv::imread(kOrl + "/" + who + "/" + std::to_string(i) + ".pgm", cv::IMREAD_GRAYSCALE);
      REQUIRE(!img.empty());
      cv::Mat flipped;
      cv::flip(img, flipped, 1);
      const FaceTemplate t = id->encode_crop(img)->face;
      const FaceTemplate of_flipped = id->encode_crop(flipped)->face;
      const FaceTemplate m = mirror_template(t);
      CHECK(mirror_template(m).values == t.values);  // its own inverse
      CHECK(m.values != t.values);
      // The computed mirror is much nearer the flipped image's template than the original is (not
      // equal to it: the flipped photo's face box differs a little, and the cells' pixel borders
      // are not exactly symmetric; at about the distance of another photo of the same person).
      const double to_mirror = distance(m, of_flipped), to_original = distance(t, of_flipped);
      closer += to_mirror < 0.85 * to_original;
      ratio_sum += to_mirror / to_original;
      ++cases;
    }
  }
  CHECK(closer == cases);
  CHECK(ratio_sum / cases < 0.7);  // measured 0.65 (0.56 .. 0.77)
  FaceTemplate other{2, {1, 2, 3}};
  CHECK(mirror_template(other).values == other.values);  // another version: unchanged
}

TEST_CASE("On ORL faces a gallery of 30 people is identified in its learned space",
          "[identity][data]") {
  if (!have_orl()) return;
  auto id = make();
  // Each person's images in numeric order: the first 5 enrolled, the other 3 identified.
  auto images = [&](const std::string& who) {
    std::vector<std::pair<int, std::string>> files;
    for (const auto& f : std::filesystem::directory_iterator(kOrl + "/" + who))
      files.emplace_back(std::stoi(f.path().stem().string()), f.path().string());
    std::sort(files.begin(), files.end());
    std::vector<FaceTemplate> out;
    for (const auto& [n, path] : files) out.push_back(encode_file(*id, path));
    return out;
  };
  std::vector<GalleryEntry> gallery;
  std::vector<std::pair<std::string, FaceTemplate>> probes;
  for (int n = 3; n <= 33; ++n) {
    if (n == 15) continue;  // not in this copy of ORL
    const std::string who = "s" + std::to_string(n);
    auto faces = images(who);
    REQUIRE(faces.size() == 8);
    gallery.push_back({who, 0, {faces.begin(), faces.begin() + 5}});
    for (size_t j = 5; j < faces.size(); ++j) probes.emplace_back(who, faces[j]);
  }
  id->set_gallery(gallery);
  REQUIRE(id->gallery_learned());
  int named_right = 0, named_wrong = 0;
  for (const auto& [who, face] : probes) {
    const auto d = id->identify({face}, 0);
    named_right += d.user_id == who;
    named_wrong += !d.user_id.empty() && d.user_id != who;
  }
  CHECK(probes.size() == 90);
  CHECK(named_right >= 80);
  CHECK(named_wrong <= 2);
  int strangers_named = 0, stranger_probes = 0;
  for (const std::string who : {"s34", "s35", "s36", "s37"}) {
    for (const auto& face : images(who)) {
      ++stranger_probes;
      strangers_named += !id->identify({face}, 0).user_id.empty();
    }
  }
  CHECK(strangers_named <= stranger_probes / 8);
  // Without the mirrored views and the within-person whitening (the learned space before them)
  // the best candidate is right less often on the same probes.
  IdentityOptions before;
  before.mirror_gallery = false;
  before.within_person_whitening = 0;
  auto old_space = make(before);
  old_space->set_gallery(gallery);
  REQUIRE(old_space->gallery_learned());
  int best_right = 0, best_right_before = 0;
  for (const auto& [who, face] : probes) {
    best_right += id->identify({face}, 0).candidates.at(0).user_id == who;
    best_right_before += old_space->identify({face}, 0).candidates.at(0).user_id == who;
  }
  WARN("closed-set rank-1 of 90 probes: " << best_right << " (before " << best_right_before
                                          << "); named right " << named_right << ", wrong "
                                          << named_wrong << ", strangers named " << strangers_named
                                          << "/" << stranger_probes);
  CHECK(best_right > best_right_before);
}

TEST_CASE("Identification goes on against the old gallery while a new one is learned",
          "[identity]") {
  auto id = make();
  // Templates of synthetic values (the space is learned from any 50 people x 5 templates, which
  // takes seconds): the old gallery's people are "old*", the new one's "new*".
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> byte(0, 255);
  auto gallery_of = [&](const std::string& prefix) {
    std::vector<GalleryEntry> g;
    for (int p = 0; p < 50; ++p) {
      GalleryEntry e{prefix + std::to_string(p), 0, {}};
      for (int t = 0; t < 5; ++t) {
        FaceTemplate f;
        for (int i = 0; i < 7552; ++i) f.values.push_back(static_cast<float>(byte(rng)));
        e.templates.push_back(std::move(f));
      }
      g.push_back(std::move(e));
    }
    return g;
  };
  auto old_gallery = gallery_of("old"), new_gallery = gallery_of("new");
  const FaceTemplate probe = old_gallery[3].templates[0];
  id->set_gallery(old_gallery);
  REQUIRE(id->gallery_learned());
  REQUIRE(id->identify({probe}, 0).candidates.at(0).user_id == "old3");
  std::atomic<bool> started{false}, done{false};
  std::thread learner([&] {
    started = true;
    id->set_gallery(new_gallery);
    done = true;
  });
  while (!started) std::this_thread::yield();
  // Answers from the old gallery arrive while the new one is still being learned.
  int answered_meanwhile = 0;
  while (!done) {
    const auto d = id->identify({probe}, 0);
    const bool still_learning = !done;
    if (still_learning && d.candidates.at(0).user_id == "old3") ++answered_meanwhile;
  }
  learner.join();
  CHECK(answered_meanwhile > 0);
  const auto after = id->identify({probe}, 0);
  CHECK(after.candidates.at(0).user_id.rfind("new", 0) == 0);
  CHECK(id->gallery_size() == 250);
}

}  // namespace
