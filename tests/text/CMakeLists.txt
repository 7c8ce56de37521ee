carf_add_test(NAME text
  SOURCES unicode_test.cc tokenizer_test.cc safetensors_test.cc bert_model_test.cc
          bert_reference_test.cc embedding_cache_test.cc embed_app_test.cc phrase_match_test.cc
          grounded_match_test.cc
  DEPS carf::text carf::core nlohmann_json::nlohmann_json
  TIMEOUT 600)
target_compile_definitions(test_text PRIVATE CARF_TEXT_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
