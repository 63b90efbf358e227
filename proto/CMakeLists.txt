# lumenfarm::proto — the wire messages, their codec, the pixel frame, the content hash and
# the abstract Transport. On the settings and the film only: no renderer, no ZeroMQ.
# The generated protobuf code is its own library so that our warnings never apply to it.
add_library(lumenfarm_proto_gen STATIC)
protobuf_generate(TARGET lumenfarm_proto_gen LANGUAGE cpp
  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/lumenfarm.proto
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR}/proto)
target_include_directories(lumenfarm_proto_gen SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(lumenfarm_proto_gen PUBLIC protobuf::libprotobuf)
set_target_properties(lumenfarm_proto_gen PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_library(lumenfarm_proto codec.cpp fixed_film.cpp content_hash.cpp asset_manifest.cpp)
add_library(lumenfarm::proto ALIAS lumenfarm_proto)
lumenfarm_headers(lumenfarm_proto proto DIRS proto)
target_link_libraries(lumenfarm_proto
  PUBLIC lumenfarm::settings lumenfarm::film lumenfarm::util TBB::tbb
  PRIVATE lumenfarm_proto_gen OpenSSL::Crypto nlohmann_json::nlohmann_json
          lumenfarm::warnings lumenfarm::sanitizers)
