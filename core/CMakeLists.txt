beamcal_add_library(core
  SOURCES cell.cc file_util.cc geometry.cc json_document.cc json_reader.cc json_writer.cc
    result_io.cc session.cc session_io.cc sha256.cc text.cc utc.cc
  DEPS Eigen3::Eigen glog::glog PRIVATE nlohmann_json::nlohmann_json)
