octcal_library(io SOURCES nrrd.cc dataset.cc preview.cc
               DEPS octcal::volume octcal::distortion nlohmann_json::nlohmann_json Teem::teem
               opencv_imgproc opencv_imgcodecs)
octcal_test(io_test SOURCES nrrd_test.cc dataset_test.cc DEPS octcal::io)
