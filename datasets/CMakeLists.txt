add_library(mmcal_datasets
  image_list.cc
  synthetic_boards.cc
)
target_link_libraries(mmcal_datasets PUBLIC mmcal_calib)
