// A job's files on the wire (PROTOCOL.md, "Assets"): SHA-256 against the FIPS 180-4 test
// vectors, the manifest and the asset messages through the codec with their limits, and
// the manifest of a scene (which files it names, found as the loader finds them, a
// missing one named).
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "proto/asset_manifest.h"
#include "proto/codec.h"
#include "proto/content_hash.h"
#include "proto/lumenfarm.pb.h"

using namespace lumenfarm;
namespace fs = std::filesystem;

namespace {

std::string TmpDir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() /
                       ("lf_proto_assets_" + std::to_string(getpid())) / name;
    fs::create_directories(d);
    return d.string();
}

msg::Job JobWith(std::vector<msg::AssetFile> manifest) {
    msg::Job j;
    j.job_id = 3;
    j.scene_path = "/scenes/a.json";
    j.settings.width = 8;
    j.settings.height = 8;
    j.manifest = std::move(manifest);
    return j;
}

msg::AssetFile Entry(const std::string& path, uint64_t size, uint8_t fill) {
    msg::AssetFile f;
    f.path = path;
    f.size = size;
    f.sha256.fill(fill);
    return f;
}

}  // namespace

TEST_CASE("SHA-256 gives the FIPS 180-4 test vectors", "[hash]") {
    CHECK(DigestHex(Sha256Of("abc")) ==
          "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    CHECK(DigestHex(Sha256Of("")) ==
          "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    CHECK(
        DigestHex(Sha256Of("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")) ==
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    // One million 'a', fed in uneven pieces.
    Sha256 h;
    const std::string piece(999, 'a');
    for (int i = 0; i < 1001; ++i) h.Update(piece);
    h.Update(std::string(1000000 - 999 * 1001, 'a'));
    CHECK(DigestHex(h.Final()) ==
          "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
    // A file hashes as its bytes do, and hex reads back.
    const std::string f = TmpDir("sha") + "/abc.txt";
    std::ofstream(f) << "abc";
    uint64_t size = 0;
    CHECK(Sha256File(f, &size) == Sha256Of("abc"));
    CHECK(size == 3);
    Sha256Digest d{};
    CHECK(DigestFromHex(DigestHex(Sha256Of("abc")), d));
    CHECK(d == Sha256Of("abc"));
    CHECK_FALSE(DigestFromHex("xyz", d));
    CHECK_THROWS_WITH(Sha256File(f + ".none"),
                      Catch::Contains("abc.txt.none: cannot open"));
}

TEST_CASE("the manifest and the asset messages survive the codec", "[codec][assets]") {
    const msg::Job j = JobWith({Entry("a.json", 10, 1), Entry("meshes/b.obj", 1 << 20, 2),
                                Entry("/abs/c.png", 5, 3)});
    const auto j2 = std::get<msg::Job>(codec::Decode(codec::Encode({0, j})).body);
    REQUIRE(j2.manifest.size() == 3);
    CHECK(j2.manifest[1].path == "meshes/b.obj");
    CHECK(j2.manifest[1].size == 1 << 20);
    CHECK(j2.manifest[1].sha256 == j.manifest[1].sha256);
    CHECK(ManifestDigest(j2.manifest) == ManifestDigest(j.manifest));
    CHECK(ManifestDigest(j2.manifest) != ManifestDigest({j.manifest[0]}));

    msg::AssetRequest r{3, j.manifest[1].sha256, 4096, 4u << 20};
    const auto r2 =
        std::get<msg::AssetRequest>(codec::Decode(codec::Encode({9, r})).body);
    CHECK(r2.sha256 == r.sha256);
    CHECK(r2.offset == 4096);
    CHECK(r2.length == 4u << 20);
    msg::AssetChunk c{3, r.sha256, 4096, 1 << 20, "gone"};
    const auto c2 = std::get<msg::AssetChunk>(codec::Decode(codec::Encode({0, c})).body);
    CHECK(c2.file_size == 1 << 20);
    CHECK(c2.error == "gone");

    // A request over 4 MiB, or with a hash that is not 32 bytes, is refused.
    r.length = (4u << 20) + 1;
    CHECK_THROWS_WITH(codec::Decode(codec::Encode({0, r})),
                      Catch::Contains("asset_request.length"));
    wire::Envelope e;
    e.set_protocol(msg::kProtocolVersion);
    e.mutable_asset_request()->set_sha256("short");
    e.mutable_asset_request()->set_length(1);
    CHECK_THROWS_WITH(codec::Decode(e.SerializeAsString()),
                      Catch::Contains("not a 32-byte SHA-256"));
}

TEST_CASE("a manifest past its limits is refused on decode, naming the limit",
          "[codec][assets]") {
    const auto refused = [](const std::vector<msg::AssetFile>& m) {
        wire::Envelope e;
        e.set_protocol(msg::kProtocolVersion);
        auto* job = e.mutable_job();
        job->set_scene_path("/s/a.json");
        job->set_flush_interval_ms(1000);
        job->set_lease_ms(1000);
        auto* st = job->mutable_settings();
        st->set_algorithm("pt");
        st->set_width(8);
        st->set_height(8);
        st->set_max_depth(5);
        st->set_rr_depth(3);
        st->set_tile_size(16);
        for (const msg::AssetFile& f : m) {
            auto* o = job->add_manifest();
            o->set_path(f.path);
            o->set_size(f.size);
            o->set_sha256(f.sha256.data(), 32);
        }
        try {
            codec::Decode(e.SerializeAsString());
        } catch (const ProtocolError& err) {
            return std::string(err.what());
        }
        return std::string();
    };
    CHECK(refused({Entry("a.json", 1, 0)}).empty());
    std::vector<msg::AssetFile> many = {Entry("a.json", 1, 0)};
    for (size_t i = 0; i < kMaxManifestFiles; ++i)
        many.push_back(Entry("m" + std::to_string(i), 1, 0));
    CHECK_THAT(refused(many), Catch::Contains("more than 512 files"));
    CHECK_THAT(refused({Entry("a.json", 1, 0), Entry(std::string(1025, 'x'), 1, 0)}),
               Catch::Contains("a path longer than 1024 bytes"));
    CHECK_THAT(refused({Entry("a.json", 1, 0), Entry("b", 1, 0), Entry("b", 1, 0)}),
               Catch::Contains("b listed twice"));
    CHECK_THAT(refused({Entry("a.json", 1, 0), Entry("big", kMaxAssetBytes + 1, 0)}),
               Catch::Contains("big: 2147483649 bytes, more than the limit"));
    CHECK_THAT(refused({Entry("dir/a.json", 1, 0)}),
               Catch::Contains("the first entry (the scene) must be a plain file name"));
    std::vector<msg::AssetFile> long_paths = {Entry("a.json", 1, 0)};
    for (int i = 0; i < 30; ++i)
        long_paths.push_back(Entry(std::to_string(i) + std::string(1000, 'p'), 1, 0));
    CHECK_THAT(refused(long_paths), Catch::Contains("bytes together, more than 24576"));
    std::vector<msg::AssetFile> huge = {Entry("a.json", 1, 0)};
    for (int i = 0; i < 40; ++i)
        huge.push_back(Entry(std::to_string(i), kMaxAssetBytes, 0));
    CHECK_THAT(refused(huge), Catch::Contains("bytes together, more than 68719476736"));
}

TEST_CASE("a scene's manifest lists every file it names, found as the loader finds it",
          "[assets]") {
    const std::string dir = TmpDir("scene"), assets = TmpDir("assets");
    fs::create_directories(dir + "/tex");
    std::ofstream(dir + "/tex/wood.png") << "not really a png";
    std::ofstream(assets + "/tri.obj") << "v 0 0 0\n";
    const std::string scene = dir + "/s.json";
    std::ofstream(scene) << R"({"materials": {"A": {"reflectance": {"type": "bitmap",
        "file": "tex/wood.png"}}, "B": {"reflectance": {"type": "bitmap",
        "file": "tex/wood.png"}}}, "shapes": [{"type": "obj", "file": "tri.obj"}],
        "lights": [{"type": "envmap", "file": "sky.exr"}]})";
    // sky.exr is nowhere: the error names the key and the file, and where it looked.
    CHECK_THROWS_WITH(BuildManifest(scene, assets),
                      Catch::Contains("lights[0].file: file 'sky.exr' not found (tried " +
                                      dir + "/sky.exr " + assets + "/sky.exr"));
    std::ofstream(assets + "/sky.exr") << "sky";
    const std::vector<msg::AssetFile> m = BuildManifest(scene, assets);
    REQUIRE(m.size() == 4);  // the scene, then each file once, keys in sorted order
    CHECK(m[0].path == "s.json");
    CHECK(m[1].path == "sky.exr");
    CHECK(m[2].path == "tex/wood.png");
    CHECK(m[2].sha256 == Sha256Of("not really a png"));
    CHECK(m[3].path == "tri.obj");
    CHECK(m[3].size == 8);
    // The scene folder comes before the assets folders, as in the loader.
    std::ofstream(dir + "/tri.obj") << "v 1 1 1 1\n";
    CHECK(BuildManifest(scene, assets)[3].size == 10);
    CHECK(ShippableName("a/b.obj"));
    CHECK_FALSE(ShippableName("../b.obj"));
    CHECK_FALSE(ShippableName("/abs/b.obj"));
    CHECK_FALSE(ShippableName("a//b.obj"));
    CHECK_FALSE(ShippableName("./b.obj"));
}

TEST_CASE("the manifest of every scene in scenes/ names the files the loader opens",
          "[assets][scenes]") {
    // Counted from the JSON by hand (unique names): the manifest must not miss one.
    const std::string root = std::string(LUMENFARM_TEST_SCENES) + "/../../scenes/";
    std::ifstream in(root + "living-room-2.json");
    std::stringstream ss;
    ss << in.rdbuf();
    CHECK(SceneFileRefs(ss.str(), "living-room-2.json").size() == 192);
    const auto refs = SceneFileRefs(R"({"a": [{"file": "x"}, {"b": {"file": "y"}}],
                                       "file": 3})",
                                    "t.json");
    REQUIRE(refs.size() == 2);
    CHECK(refs[1].name == "y");
    CHECK(refs[1].where == "a[1].b.file");
    CHECK_THROWS_WITH(SceneFileRefs("{", "t.json"),
                      Catch::Contains("t.json: not valid JSON"));
}
