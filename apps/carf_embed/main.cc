// carf_embed: runs the text encoder on queries and prints their tokens and
// embedding shapes (for users checking a model folder, and for tests).
#include <chrono>
#include <ctime>
#include <optional>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/workspace.h"
#include "carf/text/embedding_cache.h"
#include "carf/text/model_location.h"
#include "carf/text/text_encoder.h"

namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_embed", [&]() -> int {
    CLI::App app{"Encode text queries with the toolkit's BERT text encoder and print tokens, shapes and norms",
                 "carf_embed"};
    std::vector<std::string> texts;
    std::string model_flag, workspace_dir;
    bool json = false;
    int max_length = 0, repeat = 0, print_values = 0;
    bool print_states = false;
    carf::CommonFlags common;
    app.add_option("--text,-t", texts, "Query text (repeatable)")->required();
    app.add_option("--text-model", model_flag,
                   "Model folder with config.json, vocab.txt, model.safetensors (default: $CARF_TEXT_MODEL, "
                   "else " + carf::text::DefaultTextModelDir().string() + ")");
    app.add_option("--workspace,-w", workspace_dir,
                   "Cache the embeddings in this existing workspace (text_cache/)");
    app.add_option("--max-length", max_length, "Longest tokenized query incl. [CLS]/[SEP] (0 = model limit)")
        ->check(CLI::NonNegativeNumber);
    app.add_flag("--states", print_states, "With --json: every token's state (tokens x hidden, [CLS] and [SEP] included)");
    app.add_option("--values", print_values, "Also print the first N values of each sentence vector")
        ->check(CLI::NonNegativeNumber);
    app.add_option("--repeat", repeat, "Time N further encodes of each query (single thread) and report ms")
        ->check(CLI::NonNegativeNumber);
    app.add_flag("--json", json, "Print one JSON object instead of text");
    common.Add(app);
    int exit_code = 0;
    if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
    common.Apply();

    const auto load_start = std::chrono::steady_clock::now();
    const std::filesystem::path model_dir = carf::text::ResolveTextModelDir(model_flag);
    carf::text::TextEncoderOptions options;
    options.max_length = max_length;
    const auto encoder = carf::text::TextEncoder::Load(model_dir, options);
    const double load_seconds = SecondsSince(load_start);
    const carf::text::BertConfig& config = encoder->model().config();

    std::optional<carf::Workspace> workspace;
    std::optional<carf::text::EmbeddingCache> cache;
    if (!workspace_dir.empty()) {
      workspace.emplace(carf::Workspace::Open(workspace_dir, carf::Workspace::Mode::kExisting));
      cache.emplace(workspace->Path(carf::text::kWorkspaceTextCacheDir));
    }

    nlohmann::json out = {{"model", model_dir.string()},
                          {"layers", config.num_hidden_layers},
                          {"hidden_size", config.hidden_size},
                          {"max_length", encoder->max_length()},
                          {"load_seconds", load_seconds},
                          {"queries", nlohmann::json::array()}};
    if (!json) {
      fmt::print("model: {} ({} layers, hidden {}, max {} tokens), loaded in {:.3f} s\n", model_dir.string(),
                 config.num_hidden_layers, config.hidden_size, encoder->max_length(), load_seconds);
    }
    for (const std::string& text : texts) {
      const auto start = std::chrono::steady_clock::now();
      std::filesystem::path cache_file;
      const carf::text::TextEmbedding e =
          cache ? carf::text::EncodeWithCache(*encoder, *cache, text, &cache_file) : encoder->Encode(text);
      const double first_ms = 1e3 * SecondsSince(start);
      // Wall time, and CPU time of this (single-threaded) process: on a busy
      // machine the second is the one that says what one core costs.
      double mean_ms = 0.0, cpu_ms = 0.0;
      if (repeat > 0) {
        const auto bench_start = std::chrono::steady_clock::now();
        const std::clock_t cpu_start = std::clock();
        for (int i = 0; i < repeat; ++i) encoder->Encode(text);
        cpu_ms = 1e3 * static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC / repeat;
        mean_ms = 1e3 * SecondsSince(bench_start) / repeat;
      }
      const float norm = e.sentence.norm();
      std::vector<float> values(e.sentence.data(),
                                e.sentence.data() + std::min<Eigen::Index>(print_values, e.sentence.size()));
      if (json) {
        nlohmann::json q = {{"text", text},
                            {"tokens", e.tokens},
                            {"ids", e.ids},
                            {"shape", {e.token_states.rows(), e.token_states.cols()}},
                            {"sentence_norm", norm},
                            {"truncated_pieces", e.num_dropped_pieces},
                            {"first_ms", first_ms}};
        if (repeat > 0) {
          q["mean_ms"] = mean_ms;
          q["cpu_ms"] = cpu_ms;
        }
        if (print_values > 0) q["values"] = values;
        if (print_states) {
          nlohmann::json rows = nlohmann::json::array();
          for (Eigen::Index r = 0; r < e.token_states.rows(); ++r) {
            rows.push_back(std::vector<float>(e.token_states.row(r).data(), e.token_states.row(r).data() + e.token_states.cols()));
          }
          q["states"] = std::move(rows);
        }
        if (cache) q["cache_file"] = std::filesystem::relative(cache_file, workspace->root()).string();
        out["queries"].push_back(std::move(q));
        continue;
      }
      fmt::print("\"{}\": {} tokens: {}\n", text, e.num_tokens(), fmt::join(e.tokens, " "));
      fmt::print("  ids: {}\n", fmt::join(e.ids, " "));
      fmt::print("  token states: {} x {}, sentence vector norm {:.6f}{}\n", e.token_states.rows(),
                 e.token_states.cols(), norm,
                 e.num_dropped_pieces > 0 ? fmt::format(" ({} pieces truncated)", e.num_dropped_pieces) : "");
      if (print_values > 0) fmt::print("  values: {:.6f}\n", fmt::join(values, " "));
      if (cache) fmt::print("  cache: {}\n", cache_file.string());
      if (repeat > 0) {
        fmt::print("  time: {:.2f} ms per encode, {:.2f} ms CPU (mean of {})\n", mean_ms, cpu_ms, repeat);
      }
    }
    if (json) fmt::print("{}\n", out.dump(2));
    return 0;
  });
}
