carf_add_test(NAME masks
  SOURCES queries_test.cc coco_rle_test.cc candidate_voting_test.cc frame_warp_test.cc mask_io_test.cc
          import_masks_app_test.cc
  DEPS carf::masks ${OpenCV_LIBS}
  TIMEOUT 300)
