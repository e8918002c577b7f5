#include "io/safetensors.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "expect_error.h"
#include "io/state_dict.h"

namespace {
using vecset::Error;
using vecset::ErrorCode;
using vecset::io::SafeTensors;

std::string tensor_file_path(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / "vecset_io_test";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void write_raw(const std::string& path, const std::string& header, const std::string& data) {
  std::ofstream out(path, std::ios::binary);
  uint64_t n = header.size();
  for (int i = 0; i < 8; ++i) out.put(static_cast<char>((n >> (8 * i)) & 0xff));
  out << header << data;
}

using vecset::testing::code_of;

TEST(UnitSafeTensors, RoundTripKeepsValuesShapesAndDtypes) {
  const std::string p = tensor_file_path("rt.safetensors");
  auto a = torch::arange(12, torch::kFloat32).reshape({3, 4});
  auto b = torch::tensor({1, -2, 3}, torch::kInt64);
  auto c = torch::randn({2, 5}).to(torch::kFloat16);
  vecset::io::save_safetensors(p, {{"b", b}, {"a", a}, {"c", c}}, {{"format", "pt"}});
  SafeTensors st(p);
  ASSERT_EQ(st.tensors().size(), 3u);
  EXPECT_EQ(st.metadata().at("format"), "pt");
  EXPECT_TRUE(torch::equal(st.load("a"), a));
  EXPECT_TRUE(torch::equal(st.load("b", torch::kInt64), b));
  EXPECT_EQ(st.info("c").dtype, vecset::io::DType::kF16);
  EXPECT_TRUE(torch::equal(st.load("c"), c.to(torch::kFloat32)));
  EXPECT_EQ(st.load("c", torch::kFloat64).scalar_type(), torch::kFloat64);
}

TEST(UnitSafeTensors, Bf16IsWidenedExactly) {
  const std::string p = tensor_file_path("bf16.safetensors");
  auto x = torch::tensor({1.0f, -2.5f, 3.140625f}).to(torch::kBFloat16);
  vecset::io::save_safetensors(p, {{"x", x}});
  SafeTensors st(p);
  EXPECT_TRUE(torch::equal(st.load("x"), x.to(torch::kFloat32)));
}

TEST(UnitSafeTensors, MissingFileIsNotFound) {
  EXPECT_EQ(code_of([] { SafeTensors st("/nonexistent/x.safetensors"); }), ErrorCode::kNotFound);
}

TEST(UnitSafeTensors, CorruptHeadersAreRejectedWithTheTensorName) {
  const std::string p = tensor_file_path("bad.safetensors");
  struct Case {
    std::string header, data, needle;
  } cases[] = {
      {R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", std::string(4, '\0'),
       "truncated"},
      {R"({"w":{"dtype":"F33","shape":[2],"data_offsets":[0,8]}})", std::string(8, '\0'),
       "unknown dtype"},
      {R"({"w":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", std::string(8, '\0'),
       "shape x dtype"},
      {R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"v":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})",
       std::string(12, '\0'), "overlap"},
      {R"({"w":{"dtype":"F32","shape":[-2],"data_offsets":[0,8]}})", std::string(8, '\0'),
       "negative"},
      {R"({"w": nope})", "", "not valid JSON"},
      // An empty tensor between two that overlap must not hide them (the check compared each
      // tensor with the one before it only).
      {R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"e":{"dtype":"F32","shape":[0],"data_offsets":[4,4]},"v":{"dtype":"F16","shape":[2],"data_offsets":[6,10]}})",
       std::string(10, '\0'), "tensors 'w' and 'v' overlap"},
  };
  for (const auto& c : cases) {
    write_raw(p, c.header, c.data);
    try {
      SafeTensors st(p);
      ADD_FAILURE() << "accepted: " << c.header;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kCorrupt) << c.header;
      EXPECT_NE(std::string(e.what()).find(c.needle), std::string::npos) << e.what();
    }
  }
  // Header length larger than the file.
  std::ofstream(p, std::ios::binary) << std::string("\xff\xff\x00\x00\x00\x00\x00\x00{}", 10);
  EXPECT_EQ(code_of([&] { SafeTensors st(p); }), ErrorCode::kCorrupt);
  // Too short for a header at all.
  std::ofstream(p, std::ios::binary) << "abc";
  EXPECT_EQ(code_of([&] { SafeTensors st(p); }), ErrorCode::kCorrupt);
}

struct Tiny : torch::nn::Module {
  Tiny() {
    register_parameter("weight", torch::zeros({2, 3}));
    register_parameter("bias", torch::zeros({2}));
  }
};

TEST(UnitStateDict, StrictLoadCopiesValues) {
  const std::string p = tensor_file_path("ok.safetensors");
  auto w = torch::randn({2, 3});
  auto b = torch::randn({2});
  vecset::io::save_safetensors(p, {{"m.weight", w}, {"m.bias", b}, {"other.x", torch::ones({1})}});
  Tiny m;
  vecset::io::load_state_dict_strict(m, SafeTensors(p), "m.");
  EXPECT_TRUE(torch::equal(m.named_parameters()["weight"], w));
  EXPECT_TRUE(torch::equal(m.named_parameters()["bias"], b));
}

TEST(UnitStateDict, StrictLoadNamesEveryBadKey) {
  const std::string p = tensor_file_path("badkeys.safetensors");
  vecset::io::save_safetensors(p, {{"weight", torch::zeros({3, 3})}, {"extra", torch::zeros({1})}});
  Tiny m;
  try {
    vecset::io::load_state_dict_strict(m, SafeTensors(p));
    FAIL() << "strict load accepted a mismatched file";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("missing: bias [2]"), std::string::npos) << msg;
    EXPECT_NE(msg.find("unexpected: extra [1]"), std::string::npos) << msg;
    EXPECT_NE(msg.find("mis-shaped: weight: file has [3, 3], model expects [2, 3]"),
              std::string::npos)
        << msg;
  }
}

}  // namespace
