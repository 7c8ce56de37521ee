carf_add_library(NAME text
  SOURCES
    src/unicode.cc
    src/unicode_tables.cc
    src/vocab.cc
    src/bert_tokenizer.cc
    src/safetensors.cc
    src/bert_config.cc
    src/bert_model_load.cc
    src/bert_model.cc
    src/text_encoder.cc
    src/model_location.cc
    src/embedding_cache.cc
    src/phrase_match.cc
    src/colour_terms.cc
    src/grounded_match.cc
  DEPS carf::core Eigen3::Eigen nlohmann_json::nlohmann_json)
