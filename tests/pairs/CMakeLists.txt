carf_add_test(NAME pairs
  SOURCES covisibility_index_test.cc pair_mining_test.cc pairs_io_test.cc
          database_covisibility_test.cc model_covisibility_test.cc mine_pairs_app_test.cc
  DEPS carf::pairs SQLite::SQLite3)
