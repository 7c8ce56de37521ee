carf_add_test(NAME pipeline SOURCES pipeline_test.cc DEPS carf::pipelines carf::core LABELS integration TIMEOUT 900)
add_dependencies(test_pipeline carf_pipeline carf_synth carf_sfm carf_pretrain carf_import_masks carf_mine_pairs carf_train carf_eval)
carf_add_test(NAME stage_kill SOURCES stage_kill_test.cc DEPS carf::core LABELS integration TIMEOUT 900)
add_dependencies(test_stage_kill carf_pipeline carf_synth carf_sfm carf_pretrain carf_import_masks carf_mine_pairs carf_train
                 carf_query carf_eval)
# Starts a one-node Slurm cluster (scripts/slurm_local.sh) when Slurm is installed; skips the cluster cases otherwise.
carf_add_test(NAME slurm SOURCES slurm_test.cc DEPS carf::core LABELS integration TIMEOUT 900)
add_dependencies(test_slurm carf_batch carf_pipeline carf_synth carf_sfm carf_pretrain carf_import_masks carf_mine_pairs carf_train
                 carf_query carf_eval)
