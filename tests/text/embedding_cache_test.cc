#include "carf/text/embedding_cache.h"

#include <gtest/gtest.h>

#include "carf/core/workspace.h"
#include "testing/test_util.h"
#include "text_test_util.h"

namespace carf::text {
namespace {

using namespace carf::text::testing;

TextEmbedding FakeEmbedding(int tokens, int hidden, float base) {
  TextEmbedding e;
  for (int i = 0; i < tokens; ++i) {
    e.ids.push_back(100 + i);
    e.tokens.push_back("tok" + std::to_string(i));
  }
  e.token_states = RowMatrixXf::Constant(tokens, hidden, base);
  e.token_states(0, 1) = base + 1;
  e.sentence = e.token_states.colwise().mean();
  e.num_dropped_pieces = 3;
  return e;
}

TEST(EmbeddingCacheTest, RoundTripsExactly) {
  carf::testing::TempDir tmp;
  const EmbeddingCache cache(tmp / "text_cache");
  EXPECT_FALSE(cache.Load("model-a", "the chair").has_value());
  const TextEmbedding e = FakeEmbedding(4, 8, 0.25f);
  const fs::path path = cache.Store("model-a", "the chair", e);
  EXPECT_EQ(path, cache.PathFor("model-a", "the chair"));
  EXPECT_EQ(path.parent_path(), tmp / "text_cache");
  EXPECT_EQ(path.extension(), ".bin");
  const auto loaded = cache.Load("model-a", "the chair");
  ASSERT_TRUE(loaded.has_value());
  EXPECT_EQ(loaded->ids, e.ids);
  EXPECT_EQ(loaded->tokens, e.tokens);
  EXPECT_EQ(loaded->token_states, e.token_states);
  EXPECT_EQ(loaded->sentence, e.sentence);
  EXPECT_EQ(loaded->num_dropped_pieces, 3);
  // Only the entry itself: no temporary left behind.
  EXPECT_EQ(std::distance(fs::directory_iterator(tmp / "text_cache"), fs::directory_iterator()), 1);
}

TEST(EmbeddingCacheTest, KeyedByModelAndText) {
  EXPECT_NE(EmbeddingCache::Key("model-a", "the chair"), EmbeddingCache::Key("model-b", "the chair"));
  EXPECT_NE(EmbeddingCache::Key("model-a", "the chair"), EmbeddingCache::Key("model-a", "the chair "));
  EXPECT_NE(EmbeddingCache::Key("ab", "c"), EmbeddingCache::Key("a", "bc"));
  EXPECT_EQ(EmbeddingCache::Key("m", "t").size(), 16u);
  carf::testing::TempDir tmp;
  const EmbeddingCache cache(tmp.path());
  cache.Store("model-a", "the chair", FakeEmbedding(3, 4, 1.0f));
  EXPECT_FALSE(cache.Load("model-b", "the chair").has_value());
  EXPECT_FALSE(cache.Load("model-a", "The chair").has_value());
}

TEST(EmbeddingCacheTest, CorruptEntriesAreMisses) {
  carf::testing::TempDir tmp;
  const EmbeddingCache cache(tmp.path());
  const fs::path path = cache.Store("m", "text", FakeEmbedding(3, 4, 1.0f));
  const std::string bytes = ReadAll(path);
  WriteText(path, bytes.substr(0, bytes.size() - 1));
  EXPECT_FALSE(cache.Load("m", "text").has_value());
  WriteText(path, "garbage");
  EXPECT_FALSE(cache.Load("m", "text").has_value());
  WriteText(path, bytes + "x");
  EXPECT_FALSE(cache.Load("m", "text").has_value());
}

TEST(EmbeddingCacheTest, EncodeWithCacheUsesTheWorkspaceCache) {
  carf::testing::TempDir tmp;
  WriteTinyBert(tmp / "model");
  const auto encoder = TextEncoder::Load(tmp / "model");
  {
    auto ws = carf::Workspace::Open(tmp / "ws", carf::Workspace::Mode::kCreate);
    const EmbeddingCache cache(ws.Path(kWorkspaceTextCacheDir));
    fs::path file;
    const TextEmbedding first = EncodeWithCache(*encoder, cache, "the red chair", &file);
    EXPECT_TRUE(fs::exists(file));
    EXPECT_EQ(fs::relative(file, ws.root()).parent_path(), fs::path(kWorkspaceTextCacheDir));
    EXPECT_EQ(first.token_states, encoder->Encode("the red chair").token_states);

    // A second call reads the entry instead of recomputing: plant a marker.
    TextEmbedding planted = first;
    planted.token_states(0, 0) = 12345.0f;
    cache.Store(encoder->Fingerprint(), "the red chair", planted);
    EXPECT_EQ(EncodeWithCache(*encoder, cache, "the red chair").token_states(0, 0), 12345.0f);
    EXPECT_NE(EncodeWithCache(*encoder, cache, "the blue cup").token_states(0, 0), 12345.0f);
  }

  // The fingerprint changes with the weights, so a changed model misses.
  const std::string fp = encoder->Fingerprint();
  EXPECT_EQ(fp.rfind("fnv1a64:", 0), 0u);
  TinyBertSpec other;
  other.seed = 99;
  WriteTinyBert(tmp / "model2", other);
  EXPECT_NE(TextEncoder::Load(tmp / "model2")->Fingerprint(), fp);
  EXPECT_EQ(TextEncoder::Load(tmp / "model")->Fingerprint(), fp);
}

}  // namespace
}  // namespace carf::text
