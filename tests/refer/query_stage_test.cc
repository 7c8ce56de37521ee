// What a trained workspace answers, end to end on a small synthetic
// workspace: the lift and the field on trained and unseen text, the test
// split, new cameras, standardised words, guarded queries, and the refusals
// (another text model, a lift without support).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <iostream>
#include <iterator>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/stage_check.h"
#include "carf/core/workspace.h"
#include "carf/masks/mask_image.h"
#include "carf/masks/mask_io.h"
#include "carf/refer/field_io.h"
#include "carf/refer/field_predictor.h"
#include "carf/refer/lift.h"
#include "carf/refer/lift_guard.h"
#include "carf/refer/query.h"
#include "carf/refer/train_stage.h"
#include "carf/refer/training_data.h"
#include "carf/refer/view_renderer.h"
#include "carf/splat/ply_io.h"
#include "testing/test_util.h"
#include "train_stage_fixture.h"

namespace carf::refer {
namespace {

TEST_F(TrainStageTest, QueryRefusesAnotherTextModel) {
  RunTrainStage(SmallRun(scene_, 3));
  const fs::path other = dir_ / "other_bert";
  text::testing::TinyBertSpec spec;
  spec.seed = 99;
  text::testing::WriteTinyBert(other, spec);
  QueryOptions q;
  q.workspace = scene_.ws;
  q.texts = {"the red chair"};
  q.text_model_dir = other;
  try {
    RunQuery(q);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(scene_.text_model.string()), std::string::npos) << what;
    EXPECT_NE(what.find(other.string()), std::string::npos) << what;
  }
}


TEST_F(TrainStageTest, TheTestSplitIsRecordedAndHonoured) {
  WriteFileAtomic(dir_ / "test.txt", "view_05\nview_11.png\n");
  WriteFileAtomic(dir_ / "other.txt", "view_04\n");
  TrainStageOptions o = SmallRun(scene_, 3);
  o.test_views_file = dir_ / "test.txt";
  const TrainStageResult r = RunTrainStage(o);
  EXPECT_EQ(r.num_test_views, 2u);
  EXPECT_EQ(r.num_train_views, 14u);
  // Later runs use the recorded split; another list is refused unless forced.
  EXPECT_EQ(RunTrainStage(SmallRun(scene_, 4)).num_test_views, 2u);
  TrainStageOptions other = SmallRun(scene_, 4);
  other.test_views_file = dir_ / "other.txt";
  EXPECT_THROW(RunTrainStage(other), InputError);
  other.force = true;
  EXPECT_EQ(RunTrainStage(other).num_test_views, 1u);
  // The default query views are the recorded test views.
  QueryOptions q;
  q.workspace = scene_.ws;
  q.texts = {"the small lamp"};
  q.text_model_dir = scene_.text_model;
  q.write_images = false;
  const QueryResult rows = RunQuery(q);
  ASSERT_EQ(rows.rows.size(), 1u);
  EXPECT_EQ(rows.rows[0].view, "view_04.png");
}

TEST_F(TrainStageTest, QueryRendersNewCamerasFromAColmapTextModel) {
  RunTrainStage(SmallRun(scene_, 30));
  const colmap::Reconstruction model = colmap::ReadReconstruction(scene_.ws / "colmap/undistorted/sparse");
  const fs::path cams = dir_ / "cams";
  fs::create_directories(cams);
  colmap::Reconstruction one;
  one.cameras = model.cameras;
  for (const auto& [id, image] : model.images) {
    if (image.name == "view_03.png") one.images.emplace(id, image);
  }
  colmap::WriteReconstruction(one, cams, colmap::ModelFormat::kText);
  QueryOptions q;
  q.workspace = scene_.ws;
  q.texts = {"the wooden table"};
  q.text_model_dir = scene_.text_model;
  q.camera_file = cams / "cameras.txt";
  q.keep_masks = true;
  q.out_dir = dir_ / "out";
  const QueryResult from_file = RunQuery(q);
  q.camera_file.clear();
  q.views = {"view_03"};
  const QueryResult from_ws = RunQuery(q);
  ASSERT_EQ(from_file.rows.size(), 1u);
  ASSERT_EQ(from_ws.rows.size(), 1u);
  EXPECT_EQ(from_file.rows[0].view, "view_03.png");
  EXPECT_EQ(from_file.rows[0].mask.pixels, from_ws.rows[0].mask.pixels);
  EXPECT_TRUE(fs::is_regular_file(dir_ / "out/q002/view_03_overlay.png"));
  q.camera_file = dir_ / "missing/cameras.txt";
  q.views.clear();
  EXPECT_THROW(RunQuery(q), InputError);
}


// --method lift: the exact object masks lifted onto the Gaussians render back
// to themselves on training views and segment the test views; no training.
TEST_F(TrainStageTest, TheLiftOfExactMasksRendersThemBack) {
  // Exact masks under the lift's own rule: a pixel is the object where the
  // object's Gaussians carry more of its weight than the others (the scene's
  // own truth asks for half the pixel, which differs on the silhouettes).
  auto majority = [&](int k, const splat::RasterCamera& cam) {
    std::vector<float> sign(scene_.gaussians.size());
    for (size_t i = 0; i < sign.size(); ++i) sign[i] = scene_.object_of[i] == k ? 1.0f : -1.0f;
    splat::RasterContext<float> ctx;
    splat::RasterOutput<float> out;
    splat::RasterizeForward(splat::FeatureInputs(scene_.gaussians, sign.data(), 1), cam, splat::RasterOptions{}, &ctx,
                            &out);
    masks::MaskImage m(cam.width, cam.height);
    for (size_t p = 0; p < m.pixels.size(); ++p) m.pixels[p] = out.alpha[p] > 0 && out.image[p] >= 0 ? 255 : 0;
    return m;
  };
  nlohmann::json manifest = nlohmann::json::parse(ReadFile(scene_.ws / "masks/manifest.json"));
  const std::map<std::string, int> object_of_query = {{"q000", 0}, {"q001", 0}, {"q002", 1}, {"q003", 1}, {"q004", 2}};
  for (const auto& m : manifest["masks"]) {
    const std::string image = m["image"];
    const size_t v = static_cast<size_t>(std::find(scene_.view_names.begin(), scene_.view_names.end(), image) -
                                         scene_.view_names.begin());
    masks::WriteMaskPng(majority(object_of_query.at(m["query"]), scene_.cameras[v]),
                        scene_.ws / "masks" / m["file"].get<std::string>());
  }
  for (int k = 0; k < 3; ++k) {
    for (size_t v = 0; v < scene_.cameras.size(); ++v) scene_.truth[testing::kObjects[k]][v] = majority(k, scene_.cameras[v]);
  }
  TrainStageOptions o = SmallRun(scene_, 1);
  o.method = TrainMethod::kLift;
  const TrainStageResult r = RunTrainStage(o);
  EXPECT_EQ(r.method, TrainMethod::kLift);
  EXPECT_EQ(r.num_trained_queries, 5u);
  EXPECT_TRUE(r.unsupported_queries.empty());
  EXPECT_FALSE(fs::exists(scene_.ws / "field/checkpoint"));
  const FieldFiles field = ReadField(scene_.ws / "field");
  EXPECT_TRUE(field.lift);
  EXPECT_EQ(field.lift_vote.size(), 5 * scene_.gaussians.size());

  // A training view with a mask (view_01 for the chair: (1 + 0) % 5 != 3).
  QueryOptions q;
  q.workspace = scene_.ws;
  q.texts = {"the red chair"};
  q.text_model_dir = scene_.text_model;
  q.views = {"view_01"};
  q.write_images = false;
  q.keep_masks = true;
  const QueryResult train_view = RunQuery(q);
  ASSERT_EQ(train_view.rows.size(), 1u);
  EXPECT_GE(masks::MaskIoU(train_view.rows[0].mask, scene_.truth.at("chair")[1]), 0.95);
  EXPECT_GT(TestViewIoU(scene_, "the red chair", "chair"), 0.9);
  EXPECT_GT(TestViewIoU(scene_, "the wooden table", "table"), 0.9);

  // Up to date on a rerun; --force recomputes.
  EXPECT_TRUE(RunTrainStage(o).skipped_up_to_date);
  o.force = true;
  EXPECT_FALSE(RunTrainStage(o).skipped_up_to_date);

  // The fitted lift writes its logits, records how it was made and is read back as a field.
  o.train.lift.fit_steps = 4;
  RunTrainStage(o);
  const FieldFiles fitted = ReadField(scene_.ws / "field");
  EXPECT_EQ(fitted.lift_logit.size(), 5 * scene_.gaussians.size());
  EXPECT_EQ(fitted.info["lift"]["options"]["fit_steps"], 4);
  EXPECT_EQ(fitted.info["lift"]["options"]["pool"], "object");
  EXPECT_GT(TestViewIoU(scene_, "the red chair", "chair"), 0.9);
}

// Text the lift never saw is answered by the lifted query whose text is
// closest, so its masks are exactly that query's.
TEST_F(TrainStageTest, TheLiftAnswersUnseenTextWithTheClosestLiftedQuery) {
  TrainStageOptions o = SmallRun(scene_, 1);
  o.method = TrainMethod::kLift;
  RunTrainStage(o);
  QueryOptions q;
  q.workspace = scene_.ws;
  q.text_model_dir = scene_.text_model;
  q.views = {"view_00", "view_05"};
  q.write_images = false;
  q.keep_masks = true;
  q.texts = {"a chair painted red"};
  const QueryResult unseen = RunQuery(q);
  ASSERT_EQ(unseen.rows.size(), 2u);
  EXPECT_EQ(unseen.rows[0].query_id, "t000");
  const Workspace ws = Workspace::Open(scene_.ws, Workspace::Mode::kReadOnly);
  auto predictor = FieldPredictor::Load(ws, scene_.text_model);
  double score = 0;
  const size_t answer = predictor->AnsweringQuery("a chair painted red", &score);
  EXPECT_LT(score, 1.0);
  EXPECT_EQ(predictor->AnsweringQuery("THE RED CHAIR", &score), 0u);  // a trained text, case-folded
  EXPECT_EQ(score, 1.0);
  q.texts = {predictor->field().info["queries"][answer]["text"].get<std::string>()};
  const QueryResult trained = RunQuery(q);
  for (size_t v = 0; v < 2; ++v) EXPECT_EQ(unseen.rows[v].mask.pixels, trained.rows[v].mask.pixels) << v;
  // A lift has no text branch of its own.
  EXPECT_THROW(predictor->SetUnseenText(UnseenText::kField), InputError);
}

// Unseen text that names what no phrasing says: the objects' colours are
// measured from their Gaussians (red chair, brown-orange table, yellow lamp;
// no trained phrasing names yellow or orange), so the colour word finds its
// object; with the words alone (kClosestWords) the same texts are still answered.
TEST_F(TrainStageTest, UnseenTextFindsItsObjectByTheColourOfItsGaussians) {
  const fs::path model = scene_.ws.parent_path() / "colour_bert";  // the tiny model knows these words too
  text::testing::TinyBertSpec spec;
  spec.extra_words = {"yellow", "orange", "thing", "object", "one"};
  text::testing::WriteTinyBert(model, spec);
  TrainStageOptions o = SmallRun(scene_, 1);
  o.method = TrainMethod::kLift;
  o.text_model_dir = model;
  RunTrainStage(o);
  const Workspace ws = Workspace::Open(scene_.ws, Workspace::Mode::kReadOnly);
  auto predictor = FieldPredictor::Load(ws, model);
  const auto& queries = predictor->field().info["queries"];
  auto object = [&](const std::string& text) { return queries[predictor->AnsweringQuery(text)].value("object", ""); };
  EXPECT_EQ(object("the yellow thing"), "lamp");
  EXPECT_EQ(object("the orange object"), "table");
  EXPECT_EQ(object("the red one"), "chair");
  predictor->SetUnseenText(UnseenText::kClosestWords);
  EXPECT_FALSE(object("the yellow thing").empty());
  EXPECT_EQ(ParseUnseenText(UnseenTextName(UnseenText::kClosestWords)), UnseenText::kClosestWords);
}

// Unseen text through a field: by default as the trained phrasing the
// matcher picks (the same logits as that text's), with UnseenText::kField
// through the field's own text branch (other logits).
TEST_F(TrainStageTest, AFieldAnswersUnseenTextAsTheClosestObjectsPhrasingOrByItself) {
  RunTrainStage(SmallRun(scene_, 3));
  const Workspace ws = Workspace::Open(scene_.ws, Workspace::Mode::kReadOnly);
  auto predictor = FieldPredictor::Load(ws, scene_.text_model);
  EXPECT_EQ(predictor->unseen_text(), UnseenText::kClosestObject);
  const std::vector<splat::RasterCamera> cams = {scene_.cameras[0], scene_.cameras[5]};
  const std::string unseen = "the little lamp";
  const size_t answer = predictor->AnsweringQuery(unseen);
  const std::string answer_text = predictor->field().info["queries"][answer]["text"];
  EXPECT_NE(masks::FoldQueryText(answer_text), unseen);
  const auto by_object = predictor->Logits(unseen, cams);
  EXPECT_EQ(by_object, predictor->Logits(answer_text, cams));
  predictor->SetUnseenText(UnseenText::kField);
  const auto own = predictor->Logits(unseen, cams);
  ASSERT_EQ(own.size(), 2u);
  EXPECT_NE(own, by_object);
  EXPECT_EQ(predictor->Logits(answer_text, cams), by_object);  // trained text: the same either way
  EXPECT_THROW(ParseUnseenText("nearest"), InputError);
  EXPECT_EQ(ParseUnseenText(UnseenTextName(UnseenText::kField)), UnseenText::kField);
}

// --text-standardise: the field records the training words' statistics, and
// a query's logits are the model's on the words standardised by them (the
// predictor applies what the trainer did).
TEST_F(TrainStageTest, StandardisedWordsAreRecordedAndAppliedToQueries) {
  TrainStageOptions o = SmallRun(scene_, 3);
  o.model.text_standardise = true;
  RunTrainStage(o);
  const Workspace ws = Workspace::Open(scene_.ws, Workspace::Mode::kReadOnly);
  auto predictor = FieldPredictor::Load(ws, scene_.text_model);
  const FieldFiles& field = predictor->field();
  EXPECT_TRUE(field.config.text_standardise);
  const size_t h = static_cast<size_t>(field.config.text_hidden);
  ASSERT_EQ(field.text_stats.mean.size(), h);
  ASSERT_EQ(field.text_stats.scale.size(), h);

  // The statistics are the training queries' words' own: standardised by them,
  // every dimension has mean 0 and (where it varies) unit variance.
  TrainDataOptions d;
  d.need_pairs = false;
  d.test_views = field.info["split"]["test_views"].get<std::vector<std::string>>();
  TrainingData data = LoadTrainingData(ws, d, predictor->encoder());
  StandardiseWords(field.text_stats, &data.set);
  Eigen::ArrayXd sum = Eigen::ArrayXd::Zero(static_cast<Eigen::Index>(h)), sq = sum;
  double rows = 0;
  for (const TrainQuery& q : data.set.queries) {
    if (q.mask_views.empty()) continue;
    for (Eigen::Index r = 0; r < q.words.rows(); ++r) {
      const Eigen::ArrayXd x = q.words.row(r).transpose().cast<double>().array();
      sum += x;
      sq += x * x;
      rows += 1;
    }
  }
  EXPECT_LT((sum / rows).abs().maxCoeff(), 1e-4);
  EXPECT_NEAR((sq / rows).maxCoeff(), 1.0, 1e-3);

  // A query's logits: the model's on the standardised words, not on the raw ones.
  const FieldLayout layout = FieldLayout::Build(field.config, field.num_gaussians);
  FieldObjective<float> model(layout);
  const Mat<float> positions = NormalisedPositions(predictor->gaussians(), field.positions);
  Mat<float> words = WordStates(predictor->encoder(), {}, "the red chair");
  const Mat<float> raw = words;
  StandardiseWords(field.text_stats, &words);
  const std::vector<RowVec<float>> mean_camera = {RowVec<float>::Zero(kCameraDescriptorSize)};
  const std::vector<float> expected = model.Logits(field.params.data(), positions, words, mean_camera).front();
  const std::vector<float> unstandardised = model.Logits(field.params.data(), positions, raw, mean_camera).front();
  const std::vector<float> got = predictor->MeanCameraLogits("the red chair");
  ASSERT_EQ(got.size(), expected.size());
  double differs = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_NEAR(got[i], expected[i], 1e-5 * (1 + std::fabs(expected[i]))) << i;
    differs = std::max(differs, static_cast<double>(std::fabs(unstandardised[i] - expected[i])));
  }
  EXPECT_GT(differs, 1e-3);
}

// --lift-guard: every query's agreements recorded; a guarded query is answered
// by its stored logits under every camera, other text by the model; a guard
// index that is no query is refused.
TEST_F(TrainStageTest, GuardedQueriesAreAnsweredByTheStoredLiftLogits) {
  TrainStageOptions o = SmallRun(scene_, 3);
  o.train.lift_guard = true;
  RunTrainStage(o);
  FieldFiles field = ReadField(scene_.ws / "field");
  const nlohmann::json& g = field.info["guard"];
  ASSERT_EQ(g["queries"].size(), field.info["queries"].size());
  for (const nlohmann::json& row : g["queries"]) {
    EXPECT_GE(row["lift_agreement"].get<double>(), 0.0);
    EXPECT_LE(row["field_agreement"].get<double>(), 1.0);
    EXPECT_EQ(row["answer"] == "lift", row["z"].get<double>() > kGuardZ) << row.dump();
  }
  EXPECT_TRUE(field.info["training"]["lift_guard"].get<bool>());

  // Guard the first query with a known pattern and read it back through the predictor.
  const std::string text = field.info["queries"][0]["text"];
  field.guarded = {0};
  field.guard_logit.resize(field.num_gaussians);
  for (size_t i = 0; i < field.num_gaussians; ++i) field.guard_logit[i] = i % 3 == 0 ? 1.0f : -1.0f;
  field.info["guard"]["lifted"] = {0};
  WriteField(scene_.ws / "field", field);
  const Workspace ws = Workspace::Open(scene_.ws, Workspace::Mode::kReadOnly);
  auto predictor = FieldPredictor::Load(ws, scene_.text_model);
  for (const std::vector<float>& l : predictor->Logits(text, {scene_.cameras[0], scene_.cameras[5]})) {
    EXPECT_EQ(l, field.guard_logit);
  }
  EXPECT_NE(predictor->MeanCameraLogits("a phrase never trained on"), field.guard_logit);

  field.info["guard"]["lifted"] = {field.info["queries"].size()};
  WriteField(scene_.ws / "field", field);
  EXPECT_THROW(ReadField(scene_.ws / "field"), InputError);
}

// The 3D selection (FieldPredictor::Selection) is the lift of the field's own
// masks on its training views: the same set as the lift's votes (lift.h,
// checked against a naive loop in lift_test.cc) of those masks, taken as
// pseudo masks; a batch of texts gives what each text gives alone.
TEST_F(TrainStageTest, TheSelectionIsTheLiftOfTheFieldsOwnMasks) {
  TrainStageOptions o = SmallRun(scene_, 60);
  o.train.lr_field = 1e-2;  // started from the votes (the quick preset's recipe), so that 60 steps segment
  o.train.features_from_votes = true;
  o.train.pool_votes = true;
  o.train.lambda_con = 0.1;
  RunTrainStage(o);
  const Workspace ws = Workspace::Open(scene_.ws, Workspace::Mode::kReadOnly);
  auto p = FieldPredictor::Load(ws, scene_.text_model);
  const std::vector<splat::RasterCamera>& cameras = p->TrainingCameras();
  ASSERT_EQ(cameras.size(), 14u);  // 16 views, 2 held out
  const std::vector<std::string> texts = {"the red chair", "the wooden table", "a lamp standing in the corner"};
  const std::vector<std::vector<uint32_t>> batch = p->Selections(texts);
  ASSERT_EQ(batch.size(), texts.size());
  for (size_t t = 0; t < texts.size(); ++t) EXPECT_EQ(batch[t], p->Selection(texts[t])) << texts[t];

  for (size_t t = 0; t < 2; ++t) {
    TrainingSet set;
    set.positions = Mat<float>::Zero(static_cast<Eigen::Index>(p->gaussians().size()), 3);
    TrainQuery query;
    const std::vector<std::vector<float>> logits = p->Logits(texts[t], cameras);
    for (size_t v = 0; v < cameras.size(); ++v) {
      set.views.push_back({"v" + std::to_string(v), cameras[v].width, cameras[v].height, RowVec<float>::Zero(kCameraDescriptorSize)});
      query.mask_views.push_back(static_cast<int>(v));
      query.masks.push_back(p->Render(logits[v], cameras[v]).Mask().pixels);
    }
    set.queries.push_back(std::move(query));
    ViewRenderer renderer(p->gaussians(), cameras);
    const QueryVotes votes = ComputeLiftVotes(set, renderer).front();
    std::vector<uint32_t> want;
    for (size_t i = 0; i < votes.vote.size(); ++i) {
      if (votes.support[i] > 0 && votes.vote[i] > kLiftThreshold) want.push_back(static_cast<uint32_t>(i));
    }
    std::vector<uint32_t> differ;
    std::set_symmetric_difference(batch[t].begin(), batch[t].end(), want.begin(), want.end(), std::back_inserter(differ));
    EXPECT_GT(want.size(), 30u) << texts[t];
    // Only Gaussians at t = 0.5 within float rounding may fall either way.
    EXPECT_LE(differ.size(), std::max<size_t>(2, want.size() / 100)) << texts[t] << ": " << want.size() << " kept";
  }
}

TEST_F(TrainStageTest, ALiftWithoutSupportIsRefused) {
  splat::GaussianSet far = scene_.gaussians;
  for (size_t i = 0; i < far.size(); ++i) far.means[i * 3 + 1] += 1000.0f;  // far outside every view
  splat::WriteGaussiansPly(far, scene_.ws / "gaussians/point_cloud.ply");
  TrainStageOptions o = SmallRun(scene_, 1);
  o.method = TrainMethod::kLift;
  try {
    RunTrainStage(o);
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no query has lifted votes"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(scene_.ws / "field"));
}

}  // namespace
}  // namespace carf::refer
