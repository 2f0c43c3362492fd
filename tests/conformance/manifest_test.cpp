// The copied Gymnasium data is exactly what the shared conformance set recorded: every file's
// SHA-256 against manifest.json (both folders), and the row counts it lists.
#include <gtest/gtest.h>
#include <openssl/evp.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "support/csv.hpp"

namespace smarttaxi::test {
namespace {

std::string sha256_hex(const std::string& bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), digest, &len, EVP_sha256(), nullptr) != 1) {
    throw std::runtime_error("EVP_Digest failed");
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out.push_back(kHex[digest[i] >> 4]);
    out.push_back(kHex[digest[i] & 15]);
  }
  return out;
}

std::vector<std::string> sorted_ansi_names() {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(gymnasium_data("ansi"))) {
    names.push_back(e.path().filename().string());
  }
  std::sort(names.begin(), names.end());  // byte-wise order, as Python's sorted()
  return names;
}

// The manifest's "ansi/ (all files, sorted)" value: for each file in sorted name order,
// name NUL content NUL, hashed as one stream (see tests/data/gymnasium/PROVENANCE.md).
std::string ansi_folder_digest() {
  std::string stream;
  for (const std::string& name : sorted_ansi_names()) {
    stream += name;
    stream.push_back('\0');
    stream += read_file_bytes(gymnasium_data("ansi/" + name));
    stream.push_back('\0');
  }
  return sha256_hex(stream);
}

TEST(Sha256, KnownVectors) {
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

class ManifestTest : public ::testing::TestWithParam<std::string> {};

TEST_P(ManifestTest, EveryFileMatchesItsChecksum) {
  const std::string dir = GetParam();
  const auto manifest = nlohmann::json::parse(read_file_bytes(gymnasium_data(dir + "manifest.json")));
  const auto& sums = manifest.at("sha256");
  ASSERT_FALSE(sums.empty());
  for (const auto& [name, expected] : sums.items()) {
    SCOPED_TRACE(dir + name);
    if (name == "ansi/ (all files, sorted)") {
      EXPECT_EQ(ansi_folder_digest(), expected.get<std::string>());
    } else {
      EXPECT_EQ(sha256_hex(read_file_bytes(gymnasium_data(dir + name))), expected.get<std::string>());
    }
  }
}

TEST_P(ManifestTest, RowCountsMatch) {
  const std::string dir = GetParam();
  const auto manifest = nlohmann::json::parse(read_file_bytes(gymnasium_data(dir + "manifest.json")));
  for (const auto& [name, count] : manifest.at("row_counts_this_run").items()) {
    SCOPED_TRACE(dir + name);
    if (name == "ansi/") {
      EXPECT_EQ(sorted_ansi_names().size(), count.get<std::size_t>());
      continue;
    }
    const std::string text = read_file_bytes(gymnasium_data(dir + name));
    const auto lines = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
    EXPECT_EQ(lines, count.get<std::size_t>() + 1);  // plus the header
  }
}

INSTANTIATE_TEST_SUITE_P(Gymnasium, ManifestTest, ::testing::Values(std::string(), std::string("taxi_v4/")),
                         [](const auto& p) { return p.param.empty() ? std::string("v3") : std::string("v4"); });

TEST(Manifest, VersionsAreTheDocumentedOnes) {
  const auto v3 = nlohmann::json::parse(read_file_bytes(gymnasium_data("manifest.json")));
  EXPECT_EQ(v3.at("env_id"), "Taxi-v3");
  EXPECT_EQ(v3.at("gymnasium_version"), "1.2.3");
  EXPECT_EQ(v3.at("gymnasium_commit"), "365080941ea3a815ac09e57a7d4ee263a142651d");
  const auto v4 = nlohmann::json::parse(read_file_bytes(gymnasium_data("taxi_v4/manifest.json")));
  EXPECT_EQ(v4.at("env_id"), "Taxi-v4");
  EXPECT_EQ(v4.at("gymnasium_commit"), "3f0476a8cc224dcce2167cc4b6971ae0f04d5cfc");
  EXPECT_EQ(v3.at("max_episode_steps"), 200);
  EXPECT_EQ(v4.at("max_episode_steps"), 200);
}

}  // namespace
}  // namespace smarttaxi::test
